"""Write requirements.lock from `pip install --dry-run --report` output: one line per
package, its exact version and the SHA-256 of the file pip chose for this platform.

    make lock   # pip freeze of .venv -> pip's resolution report -> requirements.lock
"""

from __future__ import annotations

import json
import sys

HEADER = """\
# The exact files `make setup` installs (pip install --require-hashes --no-deps), so that
# every machine gets the environment the tests passed in: Linux x86_64, Python 3.11, torch
# and torchvision from the machine's local wheels. pyproject.toml keeps the wider ranges
# (scripts/lerobot_env.sh installs daa beside LeRobot 0.6 with torch 2.11 and numpy 2).
# Regenerate after changing a dependency and a green `make test`: `make lock`.
"""


def main(report_path: str) -> None:
    with open(report_path) as f:
        report = json.load(f)
    lines = []
    for item in sorted(report["install"], key=lambda i: i["metadata"]["name"].lower()):
        name, version = item["metadata"]["name"], item["metadata"]["version"]
        digest = item["download_info"]["archive_info"]["hashes"]["sha256"]
        lines.append(f"{name}=={version} --hash=sha256:{digest}")
    sys.stdout.write(HEADER + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main(sys.argv[1])
