"""How long the dmt command line takes to start, against bare Python and importing torch.

The plugin system promises that listing plugins and ``--help`` never import torch; this measures
what that buys. Each command runs ``--repeat`` times in a fresh interpreter; medians are reported
with ratios to bare Python start-up, all from the same run.

    python benchmarks/startup.py [--repeat 7] [--output benchmarks/results/startup.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

COMMANDS = {
    "python": [sys.executable, "-c", "pass"],
    "import_torch": [sys.executable, "-c", "import torch"],
    "dmt_help": [sys.executable, "-m", "dmt_cli", "--help"],
    "dmt_plugins_json": [sys.executable, "-m", "dmt_cli", "plugins", "--json"],
    "dmt_plugins_check": [sys.executable, "-m", "dmt_cli", "plugins", "--check", "--json"],
}
PROBE = (
    "import sys\nfrom click.testing import CliRunner\nfrom dmt_cli.main import cli\n"
    "CliRunner().invoke(cli, ['plugins', '--json'])\nprint('torch' in sys.modules)\n"
)


def median_seconds(command: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/startup.json"))
    args = parser.parse_args()
    seconds = {name: median_seconds(cmd, args.repeat) for name, cmd in COMMANDS.items()}
    probe = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True
    )
    base = seconds["python"]
    result = {
        "benchmark": "startup",
        "python": platform.python_version(),
        "repeat": args.repeat,
        "median_s": {k: round(v, 4) for k, v in seconds.items()},
        "ratio_to_bare_python": {k: round(v / base, 2) for k, v in seconds.items()},
        "plugins_json_vs_import_torch": round(
            seconds["dmt_plugins_json"] / seconds["import_torch"], 3
        ),
        "torch_imported_by_plugins_listing": probe.stdout.strip() == "True",
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
