import json, sys
out, agent, parts = sys.argv[1], sys.argv[2], sys.argv[3:]
eps = []
for p in parts:
    eps += [e for e in json.load(open(f"{p}/results.json"))["episodes"] if e["agent"] == agent]
json.dump({"episodes": eps, "meta": {"source": parts}}, open(out, "w"))
print(out, len(eps), sum(e["success"] for e in eps))
