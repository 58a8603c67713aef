#!/bin/bash
# The fluid and coupling without the muscles: the straight body towed at 0.5 L/s (tow.py) and a
# prescribed travelling wave of the paper's amplitude and wavelength, free to swim (freewave.py),
# on three grids, with a tenth of the viscosity, and with centred advection. Each run writes
# figures/data/hydro/NAME.json (configuration, half-second series, provenance) and NAME.log;
# a run that has a .log (started, or finished) is skipped, so the same command continues the batch
# and two copies can run side by side (delete a failed run's .log to run it again).
# usage: PY=.venv/bin/python bash dev/swimming/hydro_batch.sh   (from the repository root)
cd "$(dirname "$0")/../.." || exit 1
# this tree's lampreyib, even where another tree is installed in editable mode
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
PY=${PY:-python}
D=figures/data/hydro
mkdir -p $D
run() { name=$1; shift; [ -f $D/$name.json ] || [ -f $D/$name.log ] && return; echo "$name: $*"; JSON=$D/$name.json $PY "$@" > $D/$name.log 2>&1; }
# runenv NAME "VAR=VALUE ..." ARGS: the same, with those environment variables set (freewave.py's ENVELOPE, ENVSCALE)
runenv() { name=$1; vars=$2; shift 2; [ -f $D/$name.json ] || [ -f $D/$name.log ] && return; echo "$name: $vars $*"; env $vars JSON=$D/$name.json $PY "$@" > $D/$name.log 2>&1; }
run tow_nx256 dev/swimming/tow.py 256 6.283 6
run tow_nx512 dev/swimming/tow.py 512 6.283 6
run tow_nx256_mu0.001 dev/swimming/tow.py 256 6.283 6 1e5 0.001
run tow_nx512_mu0.001 dev/swimming/tow.py 512 6.283 6 1e5 0.001
run tow_nx512_kappa1 dev/swimming/tow.py 512 6.283 6 1e5 0.01 1.0
run wave_nx256 dev/swimming/freewave.py 256 8 1e5 0.12 0.8 0.01 1
run wave_nx512 dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1
run wave_nx512_mu0.001 dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.001 1
run wave_nx512_kappa1 dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1 0.030303030303030304 1.0
run tow_nx1024 dev/swimming/tow.py 1024 6.283 6
run wave_nx1024 dev/swimming/freewave.py 1024 8 1e5 0.12 0.8 0.01 1
run tow_nx1024_mu0.001 dev/swimming/tow.py 1024 6.283 6 1e5 0.001
run wave_nx2048 dev/swimming/freewave.py 2048 8 1e5 0.12 0.8 0.01 1
run wave_nx1024_kappa1 dev/swimming/freewave.py 1024 8 1e5 0.12 0.8 0.01 1 0.030303030303030304 1.0
run wave_nx512_peskin3 dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1 0.030303030303030304 0.3333333333333333 peskin3
# the prescribed wave with the amplitude envelope that the muscles give VLWσ on L/137 (its stored 10-s run,
# 6-10 s; kinematics.amplitude_envelope), as measured and scaled to the linear envelope's tail amplitude
E=figures/data/spine137/VLWs/run.h5
runenv wave_nx1024_envVLWs "ENVELOPE=$E" dev/swimming/freewave.py 1024 8 1e5 0.12 0.8 0.01 1
runenv wave_nx1024_envVLWs_x1.27 "ENVELOPE=$E ENVSCALE=1.271" dev/swimming/freewave.py 1024 8 1e5 0.12 0.8 0.01 1
runenv wave_nx512_envVLWs "ENVELOPE=$E" dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1
runenv wave_nx512_envVLWs_x1.27 "ENVELOPE=$E ENVSCALE=1.271" dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1
# the recorded midline shape of that run itself (its tangent angle and length, frame by frame from t = 0), prescribed:
# the same kinematics as the muscle-driven swimmer, less the muscles and the body's links
runenv wave_nx1024_shapeVLWs "SHAPE=figures/data/spine137/VLWs" dev/swimming/freewave.py 1024 10 1e5 0.12 0.8 0.01 1
runenv wave_nx512_shapeVLWs "SHAPE=figures/data/spine137/VLWs" dev/swimming/freewave.py 512 10 1e5 0.12 0.8 0.01 1
# the whole recorded body motion (every node: sides and spine) of VLWσ on L/137 with c = 0.003, against its
# midline alone: figures/data/hydro/nodes_VLWs_c0.003.npz is extract_nodes.py of the full run that
# figures/data/spine137c/VLWs_c0.003 compacts
runenv wave_nx1024_nodesVLWs_c0.003 "SHAPE_NODES=figures/data/hydro/nodes_VLWs_c0.003.npz" dev/swimming/freewave.py 1024 10 1e5 0.12 0.8 0.01 1
runenv wave_nx1024_shapeVLWs_c0.003 "SHAPE=figures/data/spine137c/VLWs_c0.003" dev/swimming/freewave.py 1024 10 1e5 0.12 0.8 0.01 1
# the towed body and the clean wave with the filament smoothing of the swimmer's numerics.filament_smooth_h
runenv tow_nx512_fs0.5 "FILAMENT_SMOOTH=0.5" dev/swimming/tow.py 512 6.283 6
# the clean wave with the filament smoothing of the swimmer's numerics.filament_smooth_h (0.5 h and 1 h)
runenv wave_nx512_fs0.5 "FILAMENT_SMOOTH=0.5" dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1
runenv wave_nx512_fs1 "FILAMENT_SMOOTH=1" dev/swimming/freewave.py 512 8 1e5 0.12 0.8 0.01 1
runenv wave_nx1024_fs0.5 "FILAMENT_SMOOTH=0.5" dev/swimming/freewave.py 1024 8 1e5 0.12 0.8 0.01 1
echo done
