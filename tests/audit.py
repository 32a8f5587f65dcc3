"""An audit hook for the fuzz tests: records imports of canary modules, processes started
and (when ``watch["no_open"]``) files opened, while ``watch["on"]`` is set."""

from __future__ import annotations

import sys

#: modules and callables that fuzzed data names: none may be imported or run
CANARIES = ["antigravity", "this", "tabnanny", "pickletools", "webbrowser", "turtle"]
NAMES = [f"{m}.main" for m in CANARIES] + ["os.system", "builtins.eval", "subprocess.run"]
watch: dict = {"on": False, "seen": []}


def _audit(event: str, args: tuple) -> None:
    if not watch["on"]:
        return
    if event == "import" and args and str(args[0]).split(".")[0] in CANARIES:
        watch["seen"].append((event, args[0]))
    elif event in ("os.system", "subprocess.Popen", "os.exec", "os.posix_spawn"):
        watch["seen"].append((event, args))
    elif event == "open" and watch.get("no_open"):
        watch["seen"].append((event, args[0]))


sys.addaudithook(_audit)
