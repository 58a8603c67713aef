"""Do the numerical regularisations earn their place? Short runs with each one off.

Each regularisation of :class:`lampreyib.config.NumericsConfig` that is on in a configuration is
switched off in one run of the same configuration, and the run is compared with the run that
has them all: does it stay stable, and how much do the speed, the tail excursion and the
muscles' work move? :data:`KNOBS` names each one and the value that turns it off;
:func:`variants` makes the configurations; :func:`lampreyib.records.summary` reads the runs.
"""
from __future__ import annotations

import copy

#: the regularisations, each with the configuration entry and the value that switches it off
KNOBS = {
    "muscle_rate_filter_s": 0.0,
    "muscle_rate_smooth_h": 0.0,
    "spine_bending_c": 0.0,
    "link_damping_s": 0.0,
    "lateral_spacing_c": 0.0,
}


def variants(config: dict) -> dict:
    """{name: configuration dict}: 'base' (``config`` as it is) and 'no <knob>' for each knob of
    :data:`KNOBS` that is on in it, that knob switched off and nothing else changed."""
    out = {"base": copy.deepcopy(config)}
    for k, off in KNOBS.items():
        if config.get("numerics", {}).get(k, off) != off:
            c = copy.deepcopy(config)
            c["numerics"][k] = off
            out[f"no {k}"] = c
    return out


