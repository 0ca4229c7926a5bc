"""Pool one agent's episodes of several evaluations: `python pool.py OUT.json AGENT DIR ...`
(each DIR holding a `results.json`), for `paired.py`."""

import json
import sys


def main(out: str, agent: str, parts: list[str]) -> None:
    episodes = []
    for part in parts:
        with open(f"{part}/results.json") as f:
            episodes += [e for e in json.load(f)["episodes"] if e["agent"] == agent]
    with open(out, "w") as f:
        json.dump({"episodes": episodes, "meta": {"source": parts}}, f)
    print(out, len(episodes), sum(e["success"] for e in episodes))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
