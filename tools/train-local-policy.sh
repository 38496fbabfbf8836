#!/usr/bin/env bash
# The shipped point-goal local policy's whole recipe in one command: imitation of the geodesic
# oracle (DAgger), then PPO at the paper's learning rate and two fine-tunes at lower ones, each
# phase a train-policy run initialised from the one before (docs/ppo.md, weights/policy_embedded.md).
#
#   tools/train-local-policy.sh OUT [THREADS]
#
# OUT/phase1 ... OUT/phase4 are the runs; OUT/policy.tpw is the last phase's weights and
# OUT/recipe.json the wall time and frames of every phase. Stopped at any point (Ctrl-C, a
# reboot), the same command resumes: finished phases are skipped and the interrupted one
# continues from its last checkpoint (train-policy --resume), bit for bit.
#
# Environment: TOPOPLAN (default build/bin/topoplan), MATMUL (default dnnl: the faster update on
# x86, docs/ppo.md; eigen where oneDNN is absent), SEED (default 1), EVAL (default 100 test
# episodes per phase), PPO_EPOCHS (default 4: the PPO phases' epochs per update; the DAgger
# phase keeps its 2).
set -euo pipefail

if [[ $# -lt 1 || $1 == -h || $1 == --help ]]; then
  sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
out=$1
threads=${2:-2}
bin=${TOPOPLAN:-build/bin/topoplan}
matmul=${MATMUL:-dnnl}
seed=${SEED:-1}
eval_episodes=${EVAL:-100}
ppo_epochs=${PPO_EPOCHS:-4}
[[ -x $bin ]] || { echo "train-local-policy: $bin is not an executable (build it, or set TOPOPLAN)" >&2; exit 1; }
mkdir -p "$out"

common=(--config embedded --seed "$seed" --threads "$threads" --matmul "$matmul" --eval-episodes "$eval_episodes")
# name, then the phase's own options
phases=(
  "phase1|--updates 560 --imitation-updates 560 --imitation-beta 0.5 --epochs 2 --lr 1e-3 --checkpoint-every 5"
  "phase2|--updates 1600 --lr 2.5e-4 --epochs $ppo_epochs --checkpoint-every 10"
  "phase3|--updates 400 --lr 1e-4 --epochs $ppo_epochs --checkpoint-every 10"
  "phase4|--updates 400 --lr 5e-5 --epochs $ppo_epochs --checkpoint-every 10"
)

start=$(date +%s)
init=""
for p in "${phases[@]}"; do
  name=${p%%|*}
  read -r -a own <<<"${p#*|}"
  dir=$out/$name
  args=(train-policy --out "$dir" "${common[@]}" "${own[@]}")
  [[ -n $init ]] && args+=(--init "$init")
  if [[ -f $dir/run.json ]] && grep -q '"finished": *true' "$dir/run.json"; then
    echo "train-local-policy: $name finished earlier, kept ($dir)"
  else
    [[ -f $dir/checkpoint.safetensors ]] && args+=(--resume)
    echo "train-local-policy: $name: $bin ${args[*]}"
    "$bin" "${args[@]}"
  fi
  init=$dir/policy.tpw
done
cp "$init" "$out/policy.tpw"

python3 - "$out" "$start" "$(date +%s)" "${phases[@]}" <<'EOF'
import json, sys
out, start, end, phases = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
rows, wall, frames = [], 0.0, 0
for p in phases:
    name, opts = p.split('|', 1)
    run = json.load(open(f'{out}/{name}/run.json'))
    test = run.get('test', {})
    rows.append({'phase': name, 'options': opts, 'frames': run['frames'], 'wall_s': run['wall_s_total'],
                 'matmul': run['matmul'], 'threads': run['threads'], 'test': test})
    wall += run['wall_s_total']
    frames += run['frames']
json.dump({'phases': rows, 'frames': frames, 'train_wall_s': wall, 'this_invocation_wall_s': end - start},
          open(f'{out}/recipe.json', 'w'), indent=2)
print(f'train-local-policy: {frames} frames, {wall / 60:.1f} min of training over {len(rows)} phases; '
      f'{out}/policy.tpw, {out}/recipe.json')
EOF
