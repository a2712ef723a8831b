"""Train the ``gru-phase`` estimator's shipped weights: ``pace_twin/estimators/gru_phase.npz`` and their
provenance ``gru_phase.json`` (see :mod:`pace_twin.estimators.learned`). About 2 minutes on one core.

    python scripts/train_gru_phase.py [--seed 0] [--epochs 150] [--out pace_twin/estimators]
"""

import argparse
import json

from pace_twin.estimators.learned import WEIGHTS, train


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(WEIGHTS.parent), help="folder for gru_phase.npz/.json (default: the package)")
    p.add_argument("--seed", type=int, default=0, help="seed of every draw (default 0)")
    p.add_argument("--epochs", type=int, default=150, help="epochs (default 150)")
    args = p.parse_args(argv)
    result = train(args.out, seed=args.seed, epochs=args.epochs, progress=True,
                   command=f"python scripts/train_gru_phase.py --seed {args.seed} --epochs {args.epochs}")
    print(json.dumps(result["provenance"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
