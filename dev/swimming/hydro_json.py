"""The JSON record of a tow.py or freewave.py run (set JSON=PATH): its configuration, its
half-second series, and the provenance of lampreyib.store (git commit, wall time, machine)."""
import os

from lampreyib.store import provenance, write_json


def write(config, series, wall_s):
    path = os.environ.get("JSON")
    if not path:
        return
    rec = {"config": config, "series": series, "provenance": provenance(config, wall_s)}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)

    write_json(path, rec)
    print("wrote", path)
