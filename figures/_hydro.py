"""The towed-body and prescribed-wave records of figures/data/hydro (dev/swimming/hydro_batch.sh),
read for the book's Body chapter. The records without a width_profile in their configuration were
made on the wide body (lampreyib.body.KK2006), before the thin one. ``python figures/_hydro.py`` prints their tables."""
import glob
import json
import os

import numpy as np

from _common import read_json

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data", "hydro")


def load(root=DATA):
    """{name: record} of every stored record."""
    return {os.path.basename(p)[:-5]: read_json(p) for p in sorted(glob.glob(os.path.join(root, "*.json")))}


def drag(rec, t0=4.0, t1=6.0):
    """A tow's mean drag (dyn/cm) over its half-second bins in [t0, t1)."""
    s = rec["series"]
    return float(np.mean([d for t, d in zip(s["t0"], s["drag"]) if t0 <= t < t1]))


def speeds(rec):
    """(t_mid, U in L/s) over each whole period of a prescribed-wave run: the mean node
    position's displacement along the body's mean heading over the period (negative: tail
    first)."""
    s, c = rec["series"], rec["config"]
    t, xy, rot = np.asarray(s["com_t"]), np.asarray(s["com_xy"]), np.unwrap(np.asarray(s["rotation_rad"]))
    out = []
    for a in np.arange(0.0, c["T_s"] - 1.0 + 1e-9, 1.0):
        i, j = np.searchsorted(t, a), np.searchsorted(t, a + 1.0)
        if j == t.size and t[-1] > a + 0.95:   # the last period ends at the run's last sample
            j = t.size - 1
        if j < t.size and i < j:
            head = -np.array([np.cos(rot[i:j]).mean(), np.sin(rot[i:j]).mean()])
            d = (xy[j] - xy[i]) @ (head / np.hypot(*head))
            out.append((0.5 * (t[i] + t[j]), float(d / (t[j] - t[i]) / c["L_cm"])))
    return np.array(out).reshape(-1, 2)


def speed_over(rec, t0):
    """A prescribed wave's speed along its heading over the period [t0, t0 + 1] s (L/s, from
    :func:`speeds`), or None if the record has no such period."""
    sp = speeds(rec)
    k = int(np.argmin(np.abs(sp[:, 0] - (t0 + 0.5)))) if sp.size else None
    return float(sp[k, 1]) if k is not None and abs(sp[k, 0] - (t0 + 0.5)) < 0.05 else None


def swimmer_speeds(run_dir):
    """{interval start (s): speed (L/s)} of a stored swimmer run over its successive 1-s
    intervals (lampreyib.reproduction.interval_speeds), the muscle-driven counterpart of
    :func:`speed_over`; None if the run is not stored."""
    if not os.path.exists(os.path.join(run_dir, "run.h5")):
        return None
    from lampreyib.reproduction import interval_speeds
    from lampreyib.store import Run

    r = Run(run_dir)
    t0, v = interval_speeds(r, every=1.0)
    return {round(float(a), 6): float(u) / r.metadata["length"] for a, u in zip(t0, v)}


def turn(rec):
    """The body's largest rotation from its start, degrees."""
    return float(np.degrees(np.abs(np.unwrap(np.asarray(rec["series"]["rotation_rad"]))).max()))


def changes(rec):
    """What a run changes against the batch's defaults: a tuple of 'mu' (a viscosity other than
    0.01 P), 'kappa' (an advection scheme other than κ = 1/3) and 'kernel' (a regularized delta
    other than peskin4) and 'envelope' (a stored run's measured amplitude envelope, freewave.py's
    ENVELOPE, in place of the linear one) and 'shape' (a stored run's recorded midline shape,
    freewave.py's SHAPE) and 'width' (the sides at a fraction of their distance from the spine,
    freewave.py's WIDTH) and 'thin' (the thin body, freewave.py's BODY; a record without a
    width_profile was made on the wide body), empty for a default run (on the wide body)."""
    c = rec["config"]
    return tuple(k for k, off in (("thin", c.get("width_profile", "wide") == "thin"),
                                  ("mu", abs(c["mu"] - 0.01) > 1e-12),
                                  ("kappa", abs(c.get("kappa", 1 / 3) - 1 / 3) > 1e-9),
                                  ("kernel", c.get("kernel", "peskin4") != "peskin4"),
                                  ("envelope", "envelope_from" in c),
                                  ("shape", "shape_from" in c or "shape_nodes_from" in c),
                                  ("width", c.get("width_scale", 1.0) != 1.0)) if off)


def label(rec):
    c = rec["config"]
    words = {"thin": lambda: "the thin body", "mu": lambda: f"μ = {c['mu']:g} P", "kappa": lambda: f"κ = {c.get('kappa', 1 / 3):g} (centred)",
             "kernel": lambda: f"{c.get('kernel')} delta",
             "envelope": lambda: f"{envelope_name(c)}'s envelope" + (f" × {c['envelope_scale']:g}"
                                                                     if c.get("envelope_scale", 1) != 1 else ""),
             "shape": lambda: (f"the recorded midline of {envelope_name(c, 'shape_from')}" if "shape_from" in c else
                               f"the recorded body of {nodes_name(c)}, every node"),
             "width": lambda: ("every node on the midline (a line)" if c["width_scale"] == 0 else
                               f"the sides at {c['width_scale']:g} of their distance from the spine")}
    extra = [words[k]() for k in changes(rec)]
    return f"h = L/{c['L_cm'] / c['h_cm']:.0f}" + (", " + ", ".join(extra) if extra else "")


def _source(c, key):
    """The stored run folder a record's `key` ('envelope_from' or 'shape_from') names, from the
    repository root."""
    p = c[key]
    return os.path.dirname(p) if p.endswith(".h5") else p.rstrip("/")


def _run_name(d):
    """'VLWσ' for a stored run folder VLWs, 'VLWσ, c = 0.003' for VLWs_c0.003."""
    code, _, rest = d.partition("_")
    code = code[:-1] + "σ" if code.endswith("s") and code[:-1].isupper() else code
    return code + (f", {rest.replace('c', 'c = ', 1)}" if rest.startswith("c") else (f", {rest}" if rest else ""))


def envelope_name(c, key="envelope_from"):
    """'VLWσ' for a record whose envelope (or shape) came from figures/data/spine137/VLWs."""
    return _run_name(os.path.basename(_source(c, key)))


def nodes_name(c):
    """'VLWσ, c = 0.003' for a record whose nodes came from figures/data/hydro/nodes_VLWs_c0.003.npz."""
    return _run_name(os.path.basename(c["shape_nodes_from"])[len("nodes_"):-len(".npz")])


def envelope_of(c):
    """(s, A): the prescribed wave's amplitude envelope, peak to peak in body lengths, along the
    body's arclength fraction s: the stored run's (times the scale), the recorded shape's run's
    (as that run swam it), or the linear one."""
    if "envelope_from" in c:
        return np.asarray(c["envelope_s"]), 2 * np.asarray(c["envelope_half_L"])
    if "shape_from" in c:   # the recorded run's own envelope
        from lampreyib.analysis import envelope

        return envelope(os.path.join(os.path.dirname(HERE), _source(c, "shape_from")))
    if "shape_nodes_from" in c:   # the recorded midline (the first 641 nodes) about the mean node, 6-10 s
        from lampreyib.kinematics import amplitude_envelope

        with np.load(os.path.join(os.path.dirname(HERE), c["shape_nodes_from"])) as d:
            s, A = amplitude_envelope(d["t"], d["X"][:, :641].astype(float), 6.0, 10.0, com=d["X"].astype(float).mean(1))
        return s, A / c["L_cm"]
    s = np.linspace(0, 1, 101)
    return s, 2 * c["amp_L"] * (c["head_amp_fraction"] + (1 - c["head_amp_fraction"]) * s)


def _of_kind(recs, kind):
    """The records of one kind, the default runs first, then by viscosity and grid."""
    return sorted([r for r in recs.values() if r["config"]["kind"] == kind],
                  key=lambda r: (bool(changes(r)), r["config"]["mu"], r["config"]["nx"]))


def tows(recs):
    return _of_kind(recs, "tow")


def waves(recs):
    return _of_kind(recs, "prescribed wave")


FORCEFIELD = os.path.join(HERE, "data", "forcefield")


def forcefield(name="VLWs_c0.003", root=FORCEFIELD):
    """dev/swimming/forcefield.py's comparison of a muscle-driven run with the tethered body that
    follows its nodes: (its JSON record, its vorticity crops as a dict of arrays), each None where
    it is not stored."""
    rec = crops = None
    p = os.path.join(root, name + ".json")
    if os.path.exists(p):
        with open(p) as f:
            rec = json.load(f)
    p = os.path.join(root, name + "_vort.npz")
    if os.path.exists(p):
        with np.load(p) as d:
            crops = {k: d[k] for k in d.files}
    return rec, crops



if __name__ == "__main__":
    recs = load()
    for r in tows(recs):
        c = r["config"]
        print(f"tow   {label(r):28s} drag 4–6 s {drag(r):6.1f} dyn/cm = {drag(r) / c['blasius_drag']:.2f} × Blasius "
              f"({c['blasius_drag']:.2f}, Re {c['Re']:.0f}); wall {r['provenance']['wall_s']:.0f} s")
    for r in waves(recs):
        sp = speeds(r)
        print(f"wave  {label(r):28s} U per period " + " ".join(f"{u:+.3f}" for u in sp[:, 1])
              + f" L/s; largest turn {turn(r):.0f}°; tracking {r['series']['tracking_rms_cm'] / r['config']['h_cm']:.4f} h; "
              f"wall {r['provenance']['wall_s']:.0f} s")
