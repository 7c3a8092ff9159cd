"""EtherCAT budgets (DESIGN section 9), printed as a table with the floor beside each; never asserted.

Against two virtual drives on a veth pair (their own process, as in production), with
this process at the loop's own priority and CPU (`runtime.loop.realtime.enter_realtime`,
as the loop process enters it):

1. the exchange, two ways in the same run, alternating cycle by cycle at a 1 kHz pace:
   bare pysoem (`send_processdata` + `receive_processdata`, nothing else) and the
   backend's `write` (outputs packed, LRW, WKC checked, inputs decoded); p50 / p99 / max
   in µs, as wall time and as this thread's CPU time (`time.thread_time`), the backend's
   overhead over bare pysoem and the ratio. Target: the backend adds <= 20 µs at p99.
   The backend's `between_cycles` (the AL state read every `state_check_every` cycles,
   outside the exchange) is timed apart;
2. the virtual drives' own work per frame (the compiled cyclic frame, the drives'
   firmware, the plant), from their status, as wall time (the time the process waited
   for a core is in it) and CPU time; and the same work in this process on a line
   brought to OP by register writes, as the median and the best of 30 batches of 200
   frames (hot: the work itself, without preemption or cold caches); target p50 <= 40 µs;
3. the loop's lateness on this backend: a headless velocity-pi run on the virtual rig
   in real-time mode, from its summary.

What the backend adds over bare pysoem is no system call (both make one sendto and one
recvfrom per exchange, `strace -f`), no net allocation and no thread hand-off (the
process has no other Python thread): it is the Python of `ethercat_axis.build_exchange`'s exchange, about
2 µs hot, which costs 10 to 15 times that as the first thing run after the 1 ms wait. So
the table times it three ways (hot in a tight loop, paced right after the wait, and once
more right after that), beside a fixed piece of Python timed the same ways: how much
slower this machine runs any Python cold, apart from our code (in a virtual machine a
vCPU that waits halts, and the host runs other work on the core meanwhile). `--spin-wait` makes the master wait for each
deadline on its CPU instead (as on the bench's isolated core, where nothing else runs
between cycles; it takes that core for the run). `--drives-poll-cpu N` makes the drives
poll on CPU N from shortly before each frame is due until it came, instead of sleeping
until it comes (runtime/virtual/drives_process.py `_poll`): no wake-up latency in the
round trip, at SCHED_FIFO as the sleeping drives, for a share of that core (printed either
way, with the longest pause the polling drives saw: a pinned process cannot leave its core
to a higher-priority one, e.g. benchmarks/load.py's stalls). The load average is printed
before and after.

Needs root (veth pair, raw sockets). Run: python benchmarks/bench_ethercat.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from runtime.backends.base import Sensors
from runtime.backends.ethercat import EtherCatBackend
from runtime.backends.ethercat_axis import build_exchange
from runtime.config.load import load_rig
from runtime.headless import run_headless
from runtime.loop.realtime import enter_realtime, now_ns, sleep_until
from runtime.virtual import control, frames, veth
from runtime.virtual.drives_process import build_line

ROOT = Path(__file__).resolve().parents[1]
MASTER, DRIVES = "mbbench0", "mbbench1"
BACKEND_OVERHEAD_P99_US, DRIVE_WORK_P50_US = 20.0, 40.0


def virtual_rig(start: bool):  # noqa: ANN201
    rig, _, _ = load_rig(ROOT / "presets" / "rigs" / "ethercat-virtual.yaml")
    virtual = rig.ethercat.virtual.model_copy(update={"drives_ifname": DRIVES, "start": start})
    bus = rig.ethercat.model_copy(update={"interface": MASTER, "virtual": virtual})
    return rig.model_copy(update={"ethercat": bus})


def percentile(values: list[float], share: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(share * (len(ordered) - 1)))]


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as `uptime` prints them."""
    return ", ".join(f"{value:.2f}" for value in os.getloadavg())


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (from /proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _us(start_ns: int) -> float:
    return (time.perf_counter_ns() - start_ns) / 1000.0


def spin_until(deadline_ns: int) -> None:
    """Wait for the deadline on the CPU instead of sleeping: nothing else runs on the core
    meanwhile, so the exchange finds its caches as on the bench's isolated core."""
    while now_ns() < deadline_ns:
        pass


def exchanges(backend: EtherCatBackend, seconds: float, wait=sleep_until) -> dict[str, list[float]]:
    """µs per exchange, bare pysoem and the backend's, at a 1 kHz pace, cycle by cycle in
    turn with two cycles that time no exchange: the backend's own work without the I/O
    (`no_io_calls`) and a fixed piece of Python (`fixed_python`), each right after the
    sleep (paced, as the loop runs them) and once more right after (warm), followed by an
    untimed bare exchange that keeps the drives' pace. Exchanges as wall time and as this
    thread's CPU time (`time.thread_time`: on a shared machine the wall time also holds
    what the other processes and the drives' wake-up took)."""
    master, timeout_us = backend.master, backend.bus.receive_timeout_us
    sensors, no_io = Sensors(), no_io_calls(backend)
    costs: dict[str, list[float]] = {k: [] for k in ("bare", "backend", "bare_cpu", "backend_cpu", "between",
                                                     "own_paced", "own_warm", "fixed_paced", "fixed_warm")}
    wall_ns, cpu_ns = time.perf_counter_ns, time.thread_time_ns
    backend.enable()
    deadline = now_ns()
    for n in range(int(seconds * 1000)):
        deadline += 1_000_000
        wait(deadline)  # absolute deadlines, as the loop keeps them
        if n % 4 == 1:
            cpu = cpu_ns()  # the CPU-time clock (a system call) outside the wall-time one
            start = wall_ns()
            master.send_processdata()
            master.receive_processdata(timeout_us)
            end = wall_ns()
            cpu_end = cpu_ns()
            costs["bare"].append((end - start) / 1000.0)
            costs["bare_cpu"].append((cpu_end - cpu) / 1000.0)
            continue
        if n % 4 in (2, 3):
            run = (lambda: no_io(0.01, 0.0)) if n % 4 == 2 else fixed_python
            kind = "own" if n % 4 == 2 else "fixed"
            for when in ("paced", "warm"):
                start = wall_ns()
                run()
                costs[f"{kind}_{when}"].append(_us(start))
            master.send_processdata()
            master.receive_processdata(timeout_us)
            continue
        backend.read(sensors)
        cpu = cpu_ns()
        start = wall_ns()
        backend.write(0.01, 0.0)
        end = wall_ns()
        cpu_end = cpu_ns()
        costs["backend"].append((end - start) / 1000.0)
        costs["backend_cpu"].append((cpu_end - cpu) / 1000.0)
        start = wall_ns()
        backend.between_cycles()
        costs["between"].append(_us(start))
    print(f"  working-counter misses of the backend's exchanges: {backend.misses_total}")
    costs["own"] = own_work(no_io)
    return costs


def fixed_python() -> float:
    """A fixed piece of Python (20 float multiply-adds): what running cold costs on this
    machine, apart from our code."""
    total = 0.0
    for i in range(20):
        total += i * 1.5
    return total


def no_io_calls(backend: EtherCatBackend):  # noqa: ANN201
    """The backend's exchange built on its bound cyclic calls with pysoem's send and
    receive left out (the receive answering the expected working counter): both drives'
    outputs packed into pysoem's buffers, the inputs read out and decoded, nothing sent."""
    set_motor, set_load, _, _, get_motor, get_load, timeout_us = backend._io
    expected = backend.expected_wkc
    io = set_motor, set_load, lambda: None, lambda _: expected, get_motor, get_load, timeout_us
    return build_exchange(io, backend.motor, backend.load, expected)


def own_work(no_io, n: int = 2000) -> list[float]:  # noqa: ANN001
    """µs per exchange of what the backend adds around the round trip, without the I/O and
    hot (in a tight loop): the exchange built on `no_io_calls`."""
    costs = []
    for _ in range(n):
        start = time.perf_counter_ns()
        no_io(0.01, 0.0)
        costs.append(_us(start))
    return costs


def start_drives(rig_file: Path, poll_cpu: int | None) -> subprocess.Popen[bytes]:
    extra = ["--poll-cpu", str(poll_cpu)] if poll_cpu is not None else []
    process = subprocess.Popen([sys.executable, "-m", "runtime.virtual", "--ifname", DRIVES, "--rig",
                                str(rig_file), *extra], cwd=ROOT, stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 10.0
    while not control.running(DRIVES):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            sys.exit("bench_ethercat: the virtual drives did not start")
        time.sleep(0.05)
    return process


def measure_exchange(tmp: Path, seconds: float, poll_cpu: int | None,
                     wait=sleep_until) -> tuple[dict[str, list[float]], dict, float]:
    rig = virtual_rig(start=False)
    rig_file = tmp / "drives-rig.json"
    rig_file.write_text(rig.model_dump_json(), encoding="utf-8")
    created = veth.create(MASTER, DRIVES)
    drives = start_drives(rig_file, poll_cpu)
    try:
        backend = EtherCatBackend(rig)
        backend.open()
        try:
            cpu_before, wall_before = cpu_seconds(drives.pid), time.monotonic()
            costs = exchanges(backend, seconds, wait)
            cpu_share = (cpu_seconds(drives.pid) - cpu_before) / (time.monotonic() - wall_before)
        finally:
            backend.close()
        status = control.request(DRIVES, "status")
        work = {**status["frame_work_us"], "poll_pause_max_us": status["poll_pause_max_us"],
                "poll_pauses": status["poll_pauses"]}
    finally:
        drives.terminate()
        drives.wait(5.0)
        if created:
            veth.remove(MASTER)
    return costs, work, cpu_share


def line_work_in_process() -> tuple[float, float]:
    """(median, best) µs per process-data frame of the two-drive line, in this process."""
    line = build_line(virtual_rig(start=False))
    rx, tx = (0x60400010, 0x60710010, 0x60B20010, 0x60600008), (0x60410010, 0x60640020, 0x606C0020,
                                                                  0x60770010, 0x603F0010)
    for position, drive in enumerate(line.drives):
        for index, entries in ((0x1600, rx), (0x1A00, tx)):  # the CST mapping, as the SDO writes leave it
            obj = drive.od.objects[index]
            for sub, entry in enumerate(entries, start=1):
                obj[sub].value = entry
            obj[0].value = len(entries)
        drive.od.mapping_version += 1
        esc = drive.esc  # SyncManagers, FMMUs and OP, as the master's register writes leave them
        esc.write(0x0810, struct.pack("<HHBBBB", 0x1100, 7, 0x64, 0, 1, 0), 0.0)
        esc.write(0x0818, struct.pack("<HHBBBB", 0x1180, 14, 0x20, 0, 1, 0), 0.0)
        esc.write(0x0600, struct.pack("<IHBBHBBB", 7 * position, 7, 0, 7, 0x1100, 0, 2, 1), 0.0)
        esc.write(0x0610, struct.pack("<IHBBHBBB", 14 + 14 * position, 14, 0, 7, 0x1180, 0, 1, 1), 0.0)
        struct.pack_into("<H", esc.mem, 0x0130, 0x08)
    outputs = struct.pack("<Hhhb", 0x0F, 10, 0, 10) * 2
    payload = frames.build_payload([frames.Datagram(frames.LRW, 1, 0, 0, bytearray(outputs + bytes(28)))])
    batches = []
    for _ in range(30):
        start = time.perf_counter_ns()
        for _ in range(200):
            line.process(payload, 0.0)
        batches.append(_us(start) / 200)
    return statistics.median(batches), min(batches)


def headless_lateness(tmp: Path) -> dict[str, float]:
    rig_file = tmp / "rig.json"
    rig_file.write_text(virtual_rig(start=True).model_dump_json(), encoding="utf-8")
    _, summary = run_headless("velocity-pi", rig=str(rig_file))
    return summary["timing"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the exchange measurement")
    parser.add_argument("--drives-poll-cpu", type=int, default=None, help="let the drives poll on this CPU around each frame")
    parser.add_argument("--no-headless", action="store_true", help="skip the headless run")
    parser.add_argument("--spin-wait", action="store_true",
                        help="the master waits for each deadline on its CPU instead of sleeping (an isolated core)")
    args = parser.parse_args()
    reason = veth.unavailable_reason()
    if reason:
        sys.exit(f"bench_ethercat: {reason}")
    report = enter_realtime()  # the loop's priority and CPU, as the loop process takes them
    print(f"# EtherCAT against two virtual drives ({platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}); master: {report.mode}, priority {report.priority}, CPU {report.cpu}")
    spinning = args.drives_poll_cpu is not None
    print(f"  drives: {f'polling on CPU {args.drives_poll_cpu} around each frame' if spinning else 'sleeping between frames'}; "
          f"master: {'spinning until each deadline' if args.spin_wait else 'sleeping until each deadline'}")
    print(f"  load average before: {load_average()}")
    with tempfile.TemporaryDirectory() as tmp:
        costs, work, cpu_share = measure_exchange(Path(tmp), args.seconds, args.drives_poll_cpu,
                                                  spin_until if args.spin_wait else sleep_until)
        timing = None if args.no_headless else headless_lateness(Path(tmp))
    bare, ours = costs["bare"], costs["backend"]
    bare_cpu, ours_cpu = costs["bare_cpu"], costs["backend_cpu"]
    rows = [("bare pysoem send+receive", statistics.median(bare), percentile(bare, 0.99), max(bare), ""),
            ("backend exchange (write)", statistics.median(ours), percentile(ours, 0.99), max(ours), ""),
            ("backend over bare pysoem", statistics.median(ours) - statistics.median(bare),
             percentile(ours, 0.99) - percentile(bare, 0.99), None, f"p99 <= {BACKEND_OVERHEAD_P99_US:g}"),
            ("bare pysoem, CPU time (thread_time)", statistics.median(bare_cpu), percentile(bare_cpu, 0.99),
             max(bare_cpu), ""),
            ("backend exchange, CPU time", statistics.median(ours_cpu), percentile(ours_cpu, 0.99), max(ours_cpu), ""),
            ("backend over bare pysoem, CPU time", statistics.median(ours_cpu) - statistics.median(bare_cpu),
             percentile(ours_cpu, 0.99) - percentile(bare_cpu, 0.99), None, f"p99 <= {BACKEND_OVERHEAD_P99_US:g}"),
            ("backend's own work per exchange, without the I/O (hot)", statistics.median(costs["own"]),
             percentile(costs["own"], 0.99), max(costs["own"]), f"p99 <= {BACKEND_OVERHEAD_P99_US:g}"),
            ("the same, paced: first run after the 1 ms wait", statistics.median(costs["own_paced"]),
             percentile(costs["own_paced"], 0.99), max(costs["own_paced"]), "cold"),
            ("the same, paced: run again right after", statistics.median(costs["own_warm"]),
             percentile(costs["own_warm"], 0.99), max(costs["own_warm"]), "warm"),
            ("fixed Python (20 float mul-adds), paced: first run", statistics.median(costs["fixed_paced"]),
             percentile(costs["fixed_paced"], 0.99), max(costs["fixed_paced"]), "cold"),
            ("fixed Python, run again right after", statistics.median(costs["fixed_warm"]),
             percentile(costs["fixed_warm"], 0.99), max(costs["fixed_warm"]), "warm"),
            ("between_cycles (AL state read 1 in 100)", statistics.median(costs["between"]),
             percentile(costs["between"], 0.99), max(costs["between"]), "outside the exchange")]
    if work.get("frames"):
        rows.append(("virtual drives' work per frame (in their process)", work["p50"], work["p99"], None,
                     f"p50 <= {DRIVE_WORK_P50_US:g}"))
        rows.append(("the same, CPU time (thread_time)", work["cpu_p50"], work["cpu_p99"], None,
                     f"p50 <= {DRIVE_WORK_P50_US:g}"))
    median, best = line_work_in_process()
    rows.append(("the same work in process: median / best batch", median, best, None, f"<= {DRIVE_WORK_P50_US:g}"))
    if timing is not None:
        rows += [("loop lateness (velocity-pi, 3 s)", timing["lateness_p50_us"], timing["lateness_p99_us"],
                  timing["lateness_max_us"], "p99 <= 50"),
                 ("loop compute incl. exchange", timing["compute_p50_us"], timing["compute_p99_us"],
                  timing["compute_max_us"], "")]
    print("\n| measure | p50 µs | p99 µs | max µs | floor µs |\n|---|---:|---:|---:|---|")
    for name, p50, p99, worst, floor in rows:
        shown = "" if worst is None else f"{worst:.1f}"
        print(f"| {name} | {p50:.1f} | {p99:.1f} | {shown} | {floor} |")
    ratio = statistics.median(ours) / statistics.median(bare)
    ratio99 = percentile(ours, 0.99) / percentile(bare, 0.99)
    print(f"\nbackend / bare pysoem: {ratio:.2f} at p50, {ratio99:.2f} at p99; {len(bare)} + {len(ours)} exchanges; "
          f"the drives took {100 * cpu_share:.1f} % of a core")
    if spinning:
        print(f"polling drives: longest pause between two polls {work['poll_pause_max_us']:.0f} µs, "
              f"{work['poll_pauses']} pauses over 1 ms (off their core: a frame then waits)")
    print(f"load average after: {load_average()} ({os.cpu_count()} cores)")
    if timing is not None:
        print(f"loop overruns {timing['overruns']}; real-time: {timing['realtime_mode']}")
    assert not control.running(DRIVES)


if __name__ == "__main__":
    main()
