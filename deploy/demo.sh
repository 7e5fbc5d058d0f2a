#!/usr/bin/env bash
# The main job: a live Facecast session with two simulated participants and a viewer, on loopback,
# no hardware needed. Expects a build in build/ (deploy/quickstart.sh demo makes it).
#
#  1. Enrolment, for two simulated people (subjects A and B): a training session (simulated strain
#     gauges + camera + ground truth) -> train the per-user model -> a new wearing of the headset ->
#     calibrate it; and a personalised face model from ten neutral frames of their camera.
#  2. A rendezvous server on 127.0.0.1 with a fresh key, and connect tokens for two publishing
#     participants and one subscribe-only viewer.
#  3. Both participants go live: `facecast-capture simulate --live` plays each simulated headset in
#     real time (strain datagrams at 100 Hz, the camera's scene at 30 Hz), and `facecast-capture
#     run` maps the sensors to the 28 channels and publishes them; each receives the other's.
#  4. The viewer joins, shows one avatar per participant, and writes two screenshots a few seconds
#     apart (headless under Xvfb when there is no $DISPLAY). On a desktop ($DISPLAY set, run from a
#     terminal) the viewer then stays open on the live session, with orbit, zoom and --stats,
#     until you close it; the participants keep going until then (at most an hour).
#
# Environment: FACECAST_DEMO_DIR (default build/demo), FACECAST_BIN_DIR (default build/bin),
# FACECAST_DEMO_PORT (default 47000; the
# metrics port is one above, the simulated headsets use the six ports above that).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${FACECAST_BIN_DIR:-$PWD/build/bin}
out=${FACECAST_DEMO_DIR:-$PWD/build/demo}
port=${FACECAST_DEMO_PORT:-47000}
server=127.0.0.1:$port
metrics=127.0.0.1:$((port + 1))
rm -rf "$out"
mkdir -p "$out"
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
step() { printf '\n== %s\n' "$*"; }

step "1. enrolment: train, calibrate and personalise two simulated participants"
for subject in 0 1; do
  name=$([ $subject = 0 ] && echo A || echo B)
  d=$out/$name
  "$bin/facecast-capture" simulate --out "$d/training" --subject $subject --wearing 0 --duration 60
  "$bin/facecast-capture" train --recording "$d/training/performance.csv" \
    --reference "$d/training/sequence.csv" --out "$d/user.model"
  "$bin/facecast-capture" simulate --out "$d/wearing1" --subject $subject --wearing 1 --duration 30
  "$bin/facecast-capture" calibrate --model "$d/user.model" --recording "$d/wearing1/sequence.csv" \
    --out "$d/wearing1.calib"
  # The face: avatar 1 for A, 2 for B (the synthetic camera renders that person).
  "$bin/facecast-capture" render --out "$d/neutral" --seed $((subject + 1)) --neutral --frames 10 2>/dev/null
  "$bin/facecast-capture" personalize --sequence "$d/neutral" --out "$d/face.model" 2>/dev/null
done

step "2. server on $server (metrics on http://$metrics/metrics) and tokens"
"$bin/facecast-server" --generate-key "$out/server.key"
"$bin/facecast-server" --listen "$server" --key "$out/server.key" --metrics "$metrics" \
  >"$out/server.log" 2>&1 &
server_pid=$!
pids+=($server_pid)
sleep 0.3
if ! kill -0 "$server_pid" 2>/dev/null; then
  echo "demo: the server did not start (port $port taken? set FACECAST_DEMO_PORT):" >&2
  cat "$out/server.log" >&2
  exit 1
fi
for id in 1 2; do
  "$bin/facecast-token" --key "$out/server.key" --server "$server" --session demo \
    --participant $id --role publish --out "$out/participant$id.token"
done
"$bin/facecast-token" --key "$out/server.key" --server "$server" --session demo \
  --participant 100 --role subscribe --out "$out/viewer.token"

step "3. participants 1 (A) and 2 (B) go live on their simulated headsets"
# Each headset's head pose travels as pose datagrams (capture/pose) to its `run`.
pose_flag() { echo "--pose udp://127.0.0.1:$((port + 6 + $1))"; }
# A person at a desktop gets the window at the end (tests and CI run without a terminal).
interactive=
if [ -n "${DISPLAY:-}" ] && [ -t 0 ] && [ -t 1 ]; then interactive=1; fi
seconds=$([ -n "$interactive" ] && echo 3600 || echo 120)
publishers=()
for id in 1 2; do
  name=$([ $id = 1 ] && echo A || echo B)
  strain_port=$((port + 2 * id + 1))
  camera_port=$((port + 2 * id + 2))
  "$bin/facecast-capture" run --model "$out/$name/user.model" --face "$out/$name/face.model" \
    --token "$out/participant$id.token" --calibration "$out/$name/wearing1.calib" \
    --strain udp://127.0.0.1:$strain_port --rgbd synthetic:$id@127.0.0.1:$camera_port $(pose_flag $id) \
    --seconds "$seconds" --quiet >"$out/participant$id.out" 2>"$out/participant$id.log" &
  publishers+=($!)
  pids+=($!)
done
sleep 3  # Each `run` builds its synthetic camera's person before it listens.
for id in 1 2; do
  "$bin/facecast-capture" simulate --live --subject $((id - 1)) --wearing 1 --loop \
    --strain udp://127.0.0.1:$((port + 2 * id + 1)) --camera 127.0.0.1:$((port + 2 * id + 2)) \
    $(pose_flag $id) >"$out/headset$id.out" 2>&1 &
  pids+=($!)
done
sleep 2

step "4. the viewer joins and takes screenshots"
# --eyes: the headset does not see the eyes; the avatars blink and look about by themselves.
viewer=("$bin/facecast-viewer" --server "$server" --token "$out/viewer.token" --size 1280x720 --eyes)
run_viewer() {
  if [ -n "${DISPLAY:-}" ]; then "${viewer[@]}" "$@"; else xvfb-run -a "${viewer[@]}" "$@"; fi
}
run_viewer --frames 90 --screenshot "$out/session-1.png" 2>"$out/viewer-1.log"
sleep 2
run_viewer --frames 30 --screenshot "$out/session-2.png" 2>"$out/viewer-2.log"
grep -E "joined|shown as|wrote" "$out/viewer-1.log" || true

if [ -n "$interactive" ]; then
  step "5. the live session in a window: drag to orbit, wheel to zoom, R resets, Q or closing it ends the demo"
  "${viewer[@]}" --stats 2>"$out/viewer-window.log" || true
fi

step "summary"
kill -INT "${publishers[@]}"
wait "${publishers[@]}" || true
for id in 1 2; do printf 'participant %s: ' $id; tail -n 1 "$out/participant$id.out"; done
if command -v curl >/dev/null; then
  curl -s "http://$metrics/metrics" | grep -E '^facecast_(packets|bytes)_(in|out)_total|^facecast_frames_relayed_total' || true
fi
printf 'screenshots: %s %s\nlogs and files: %s\n' "$out/session-1.png" "$out/session-2.png" "$out"
grep -q "2 avatar" "$out/viewer-1.log" || { echo "demo: the viewer did not show both participants" >&2; exit 1; }
for id in 1 2; do
  # "published N frames (M while not connected), received K frames from others": N and K above 0.
  if ! grep -Eq '^published [1-9][0-9]* frames .*received [1-9][0-9]* frames' "$out/participant$id.out"; then
    echo "demo: participant $id did not both publish and receive frames" >&2
    exit 1
  fi
done
