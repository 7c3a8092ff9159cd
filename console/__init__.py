"""motionbench's operator console: a Textual client of the runtime (DESIGN section 2).

It imports only the runtime's IPC client and protocol and its config (presets); it
never touches the loop. Killing it leaves the runtime to its `on_console_loss` policy.
"""
