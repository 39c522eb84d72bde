"""Whether two saved policies hold the same tensors, bit for bit: ``python reports/same_tensors.py A.zip B.zip``.

Reads each file's ``state_dict`` (the trainer's ``final_policy.zip`` and a committed policy alike),
prints one line and exits 0 when both have the same keys and every tensor is ``torch.equal``, 1 otherwise.
A speed-up that changes no bit leaves a seed's retrained policy equal to the committed one.
"""

from __future__ import annotations

import sys


def main(argv: list[str]) -> int:
    import torch

    if len(argv) != 2:
        raise SystemExit("same_tensors.py: error: give two policy files, e.g. runs/R/final_policy.zip policies/P.zip")
    a, b = (torch.load(p, map_location="cpu", weights_only=False)["state_dict"] for p in argv)
    same = a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    print(("every tensor equal" if same else "tensors DIFFER") + f": the {len(a)} tensors of {argv[0]} and {argv[1]}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
