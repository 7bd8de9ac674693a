"""A weight average ("model soup", Wortsman et al., 2022) of estimators fine-tuned from one start.

    python -m experiments.universal.universal2.soup OUT DIR [DIR ...]

Each DIR is an estimator directory, or 'shipped' (the universal2 that ships).

The estimators must share the family, architecture, input scaler, criteria normaliser and
design (fine-tunes of one estimator do); OUT is an estimator with their mean weights and the blur
esojax fit records (smooth 0.75), for `benchmarks/universal.py --universal2 OUT`.
"""

import dataclasses
import hashlib
import sys

import jax
from flax import serialization

import esojax


def main(out: str, *sources: str) -> None:
    parts = [esojax.load_estimator("universal2", None if s == "shipped" else s) for s in sources]
    first = parts[0]

    def start(e):  # what fine-tunes of one start share
        return e.plant, e.model_spec, e.scaler, e.criteria_normaliser, e.design

    for source, part in zip(sources[1:], parts[1:], strict=True):
        if start(part) != start(first):
            raise SystemExit(f"{source} is not a fine-tune of {sources[0]}'s start: cannot average")
    params = jax.tree_util.tree_map(lambda *a: sum(a) / len(a), *[p.params for p in parts])
    # The first part's own record stays the top one (its training stages, as every estimator's),
    # the others' beside it; each part named by its weights' checksum too, since 'shipped' means
    # another file once a soup ships (the bytes Estimator.save writes as params.msgpack).
    digests = [hashlib.sha256(serialization.to_bytes(p.params)).hexdigest()[:16] for p in parts]
    info = first.info | {
        "soup_of": [f"{s} (params.msgpack sha256 {d})" for s, d in zip(sources, digests, strict=True)],
        "averaged_with": [p.info for p in parts[1:]],
    }
    # No calibration: one belongs to the weights it was measured on, and the shipped one has one.
    soup = dataclasses.replace(first, params=params, info=info, smooth=0.75, calibration=None)
    soup.save(out)
    print(f"{out}: the mean weights of {', '.join(sources)}")


if __name__ == "__main__":
    main(*sys.argv[1:])
