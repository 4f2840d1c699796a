"""Run every benchmark, print its figures and write them all to bench/results.json."""

import json
from pathlib import Path

import design_time
import loop_rate
import offline_speed

RESULTS = Path(__file__).resolve().parent / "results.json"


def main():
    results = {"loop_rate": loop_rate.main([]), "design_time": design_time.main([]),
               "offline_speed": offline_speed.main([])}
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"written {RESULTS}")


if __name__ == "__main__":
    main()
