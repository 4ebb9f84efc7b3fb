"""The objectives of two `opportune bench solve` runs' JSON, instance by instance.

    python objectives.py BEFORE.json AFTER.json
"""

import json, statistics, sys
a = {r["case"]: r for r in json.load(open(sys.argv[1]))["records"]}
b = {r["case"]: r for r in json.load(open(sys.argv[2]))["records"]}
worse, better, same, rel = [], [], 0, []
for c in a:
    oa, ob = a[c]["objective"], b[c]["objective"]
    if oa is None or ob is None:
        print("only one has a schedule:", c, oa, ob); continue
    d = (ob - oa) / oa * 100
    rel.append(d)
    if ob > oa: worse.append((d, c))
    elif ob < oa: better.append((d, c))
    else: same += 1
print(f"{len(rel)} with both; same {same}, lower after {len(better)}, higher after {len(worse)}")
print("median change %.3f %%, mean %.3f %%" % (statistics.median(rel), statistics.mean(rel)))
print("worst after:", sorted(worse)[-5:])
print("best after:", sorted(better)[:5])
