"""The objectives of two `opportune bench solve` runs' JSON, instance by instance.

    python objectives.py BEFORE.json AFTER.json
"""

import json
import statistics
import sys


def objectives(path: str) -> dict[str, int | None]:
    with open(path) as f:
        return {r["case"]: r["objective"] for r in json.load(f)["records"]}


def main() -> None:
    before, after = objectives(sys.argv[1]), objectives(sys.argv[2])
    lower, higher, same, change = [], [], 0, []
    for case, old in before.items():
        new = after.get(case)
        if old is None or new is None:
            print(f"a schedule on one side only: {case} before {old} after {new}")
            continue
        d = (new - old) / old * 100
        change.append(d)
        if new > old:
            higher.append((d, case))
        elif new < old:
            lower.append((d, case))
        else:
            same += 1
    print(f"{len(change)} with a schedule on both sides: the same {same}, lower after {len(lower)}, higher after {len(higher)}")
    print(f"median change {statistics.median(change):.3f} %, mean {statistics.mean(change):.3f} %")
    print("most higher after:", sorted(higher)[-5:])
    print("most lower after:", sorted(lower)[:5])


if __name__ == "__main__":
    main()
