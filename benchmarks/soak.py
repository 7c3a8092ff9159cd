"""A day at the bench: many mixed start/stop cycles against one served runtime, and the
server's resources before, every 100 cycles and after.

Part 1 (the soak, issue 18): one `motionbench serve` on sim-paper, driven over its socket
(runtime.ipc.client) through N cycles of a short velocity-pi run, mixed with refused starts
(a second start while one runs, a start while tripped), E-stop trips and resets, stops and
aborts. It prints the server's RSS, threads, open file descriptors and the /dev/shm entries
of this machine before, every 100 cycles and after, and the growth per 100 cycles.
Targets: after 1000 mixed cycles threads equal to idle, RSS growth under 20 MB.

Part 2 (bounded memory, issue 10.5, `--memory`): the server's RSS after a 60 s and a 600 s
velocity-pi run at 1 kHz (as fast as possible, recorded to an .rrd); target: they differ
by less than 50 MB (every row of the runs stays on disk, not in the server).

Run: python benchmarks/soak.py [--cycles 1000] [--memory] [--check]
`--check` exits 1 when threads do not return to idle or RSS grows by more than the target
(tests/runtime/test_soak.py runs 100 cycles that way).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from runtime.errors import CommandRefused
from runtime.ipc.client import RuntimeClient

RSS_GROWTH_LIMIT_MB = 20.0  # over the whole soak (issue 18)
MEMORY_DIFFERENCE_LIMIT_MB = 50.0  # 600 s run against 60 s run (issue 10.5)
RUN_S = 0.15  # each cycle's run: long enough to move, short enough for many cycles


@dataclass(frozen=True)
class Resources:
    """What a process holds: resident memory, threads, open descriptors, shared-memory
    segments it maps; and the entries of /dev/shm (the whole machine's: other programs too)."""

    rss_mb: float
    threads: int
    fds: int
    shm_mapped: int
    shm_entries: int

    @classmethod
    def of(cls, pid: int) -> Resources:
        status = Path(f"/proc/{pid}/status").read_text().splitlines()
        fields = dict(line.split(":", 1) for line in status if ":" in line)
        maps = Path(f"/proc/{pid}/maps").read_text().splitlines()
        mapped = {line.split()[-1] for line in maps if "/dev/shm/" in line}
        return cls(int(fields["VmRSS"].split()[0]) / 1024.0, int(fields["Threads"]),
                   len(os.listdir(f"/proc/{pid}/fd")), len(mapped), len(os.listdir("/dev/shm")))


def serve(socket_path: Path) -> subprocess.Popen:
    """`motionbench serve` on sim-paper, waited for until its socket answers."""
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--socket", str(socket_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 180.0  # a loaded machine needs long; an answer ends the wait
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"motionbench serve exited: {proc.stdout.read()}")
        if socket_path.exists():
            try:
                with RuntimeClient(socket_path, timeout_s=5.0) as client:
                    client.call("status")
                return proc
            except Exception:  # noqa: BLE001 - not serving yet
                pass
        if time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError("motionbench serve did not answer within 180 s")
        time.sleep(0.1)


def wait_until(client: RuntimeClient, done, what: str, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        status = client.call("status")
        if done(status):
            return status
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not happen within {timeout_s:g} s: {status['state']}")
        time.sleep(0.02)


def run_ended(status: dict) -> bool:
    return status.get("run", {}).get("ended", False) and status["state"] in ("idle", "tripped")


def one_cycle(client: RuntimeClient, n: int, save_dir: Path) -> None:
    """One start to its end, with the n-th cycle's mix of refusals, trips and resets."""
    save = save_dir / f"run-{n % 4}.rrd" if n % 2 == 0 else None  # names reused: never overwritten
    client.call("start", preset="velocity-pi", set={"duration_s": RUN_S}, save=str(save) if save else None)
    try:  # a second start while one runs is refused, and changes nothing
        client.call("start", preset="velocity-pi", set={"duration_s": RUN_S})
    except CommandRefused:
        pass
    if n % 5 == 1:
        client.call("estop", reason="soak")
    elif n % 5 == 2:
        _refused(client, "stop")  # may come after the end
    elif n % 5 == 3:
        _refused(client, "abort")
    status = wait_until(client, run_ended, "the end of a run")
    if n % 5 == 1:  # an E-stop latches even after the end (the status may lag a snapshot behind)
        status = wait_until(client, lambda s: s["state"] == "tripped", "the E-stop's latch")
    if status["state"] == "tripped":
        _refused(client, "start", preset="velocity-pi")  # refused while tripped
        wait_until(client, lambda s: not s["live"]["torque_on"], "torque off")
        client.call("reset")
    if save is not None:
        for stale in save_dir.glob("run-*-*.rrd"):  # the numbered copies a reused name made
            stale.unlink()


def _refused(client: RuntimeClient, cmd: str, **args) -> None:
    try:
        client.call(cmd, **args)
    except CommandRefused:
        pass


def soak(cycles: int, warm_up: int = 50, every: int = 100) -> tuple[list[tuple[int, Resources]], Resources]:
    """Mixed cycles against one served runtime; the resources at 0, every `every`, the end,
    and the idle state after `warm_up` cycles (rerun's encoders loaded, the worker pool and
    its allocator arenas filled, the bounded logs full): growth is counted from there."""
    with tempfile.TemporaryDirectory(prefix="motionbench-soak-") as tmp:
        folder = Path(tmp)
        proc = serve(folder / "rt.sock")
        try:
            with RuntimeClient(folder / "rt.sock", timeout_s=30.0) as client:
                samples = [(0, Resources.of(proc.pid))]
                warm_up_workers(folder / "rt.sock")
                for n in range(warm_up):
                    one_cycle(client, n, folder)
                idle = Resources.of(proc.pid)
                for n in range(1, cycles + 1):
                    one_cycle(client, n, folder)
                    if n % every == 0 or n == cycles:
                        samples.append((n, Resources.of(proc.pid)))
            return samples, idle
        finally:
            proc.terminate()
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)


def warm_up_workers(socket_path: Path, clients: int = 8, calls: int = 25) -> None:
    """Concurrent status calls, so the server's worker pool (asyncio.to_thread: at most
    min(32, cores + 4) threads, made on demand) has all its threads before idle is taken."""
    def poll() -> None:
        with RuntimeClient(socket_path, timeout_s=30.0) as client:
            for _ in range(calls):
                client.call("status")

    threads = [threading.Thread(target=poll) for _ in range(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()


def print_soak(samples: list[tuple[int, Resources]], idle: Resources) -> None:
    print(f"soak: {samples[-1][0]} mixed cycles against one served runtime (sim-paper, {RUN_S} s runs), "
          "counted after the warm-up")
    print(f"{'cycles':>7} {'RSS MB':>8} {'threads':>8} {'fds':>5} {'shm mapped':>11} {'/dev/shm':>9}")
    rows = [("idle", idle), *((str(n), r) for n, r in samples)]
    for name, r in rows:
        print(f"{name:>7} {r.rss_mb:8.1f} {r.threads:8d} {r.fds:5d} {r.shm_mapped:11d} {r.shm_entries:9d}"
              + ("  (after warm-up)" if name == "idle" else "  (server up, nothing run)" if name == "0" else ""))
    last_n, last = samples[-1]
    per100 = 100.0 / max(1, last_n)
    print(f"growth per 100 cycles: RSS {(last.rss_mb - idle.rss_mb) * per100:+.2f} MB, threads "
          f"{(last.threads - idle.threads) * per100:+.2f}, fds {(last.fds - idle.fds) * per100:+.2f}, "
          f"shm mapped {(last.shm_mapped - idle.shm_mapped) * per100:+.2f}, "
          f"/dev/shm {(last.shm_entries - idle.shm_entries) * per100:+.2f} (machine-wide, not checked)")
    print(f"target: threads equal to idle ({idle.threads}), RSS growth < {RSS_GROWTH_LIMIT_MB:g} MB over the soak")


def soak_problems(samples: list[tuple[int, Resources]], idle: Resources) -> list[str]:
    last = samples[-1][1]
    problems = []
    if last.threads > idle.threads:
        problems.append(f"threads {idle.threads} after warm-up, {last.threads} at the end")
    if last.rss_mb - idle.rss_mb > RSS_GROWTH_LIMIT_MB:
        problems.append(f"RSS grew {last.rss_mb - idle.rss_mb:.1f} MB (limit {RSS_GROWTH_LIMIT_MB:g} MB)")
    if last.fds > idle.fds:
        problems.append(f"open files {idle.fds} after warm-up, {last.fds} at the end")
    if last.shm_mapped > idle.shm_mapped:
        problems.append(f"shared memory mapped {idle.shm_mapped} after warm-up, {last.shm_mapped} at the end")
    return problems


def memory(durations_s: tuple[float, ...] = (60.0, 600.0)) -> list[tuple[float, float, int]]:
    """(run duration, server RSS after it, rows) for velocity-pi runs as fast as possible,
    one after another in one runtime (this process is the server)."""
    from runtime.config.load import load_rig
    from runtime.presets import load_preset
    from runtime.loop_host import Runtime

    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, as_fast_as_possible=True, realtime=False)
    runtime.start()
    out = []
    try:
        with tempfile.TemporaryDirectory(prefix="motionbench-memory-") as tmp:
            for duration_s in durations_s:
                exp = load_preset("velocity-pi", overrides=(f"duration_s={duration_s:g}",))
                run = runtime.start_run(exp, Path(tmp) / f"run-{duration_s:g}.rrd")
                runtime.wait_run()
                rows = run.rows.rows
                out.append((duration_s, Resources.of(os.getpid()).rss_mb, rows))
    finally:
        runtime.close()
    return out


def print_memory(results: list[tuple[float, float, int]]) -> None:
    print("bounded memory: server RSS after a run at 1 kHz (as fast as possible, recorded)")
    print(f"{'run s':>7} {'rows':>9} {'RSS MB':>8}")
    for duration_s, rss_mb, rows in results:
        print(f"{duration_s:7g} {rows:9d} {rss_mb:8.1f}")
    difference = results[-1][1] - results[0][1]
    print(f"difference {difference:+.1f} MB; target < {MEMORY_DIFFERENCE_LIMIT_MB:g} MB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=1000, help="mixed start/stop cycles (default 1000; 0: none)")
    parser.add_argument("--warm-up", type=int, default=50, help="cycles before idle is taken (default 50)")
    parser.add_argument("--memory", action="store_true", help="also the 60 s / 600 s memory comparison")
    parser.add_argument("--check", action="store_true", help="exit 1 on growth beyond the targets")
    args = parser.parse_args()
    if args.cycles < 0 or args.warm_up < 0:
        parser.error(f"--cycles and --warm-up must be 0 or more, got {args.cycles} and {args.warm_up}")
    problems = []
    if args.cycles:  # 0: only the memory comparison
        samples, idle = soak(args.cycles, args.warm_up)
        print_soak(samples, idle)
        problems += soak_problems(samples, idle)
    if args.memory:
        results = memory()
        print_memory(results)
        if results[-1][1] - results[0][1] >= MEMORY_DIFFERENCE_LIMIT_MB:
            problems.append("RSS after the 600 s run exceeds the 60 s run's by the limit or more")
    for problem in problems:
        print(f"GROWTH: {problem}")
    return 1 if args.check and problems else 0


if __name__ == "__main__":
    sys.exit(main())
