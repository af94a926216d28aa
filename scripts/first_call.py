"""B12, the first call's latency in fresh processes (its code is benchmarks/b12_first_call.py)."""

from benchmarks.b12_first_call import main

if __name__ == "__main__":
    main()
