#!/usr/bin/env bash
# Bad, edge and load inputs against the release binary, each expected to be refused (exit 2,
# a message on stderr, no output folder left). Prints one line per input that is not, and
# the counts per class: panics, hangs (over 60 s), silent acceptances (exit 0), other exit
# codes, unclear messages (no `error:` line, or a number of 25+ characters), partial outputs. Usage: scripts/bad-inputs.sh [path/to/pantoscope]
set -u
BIN=${1:-$(cd "$(dirname "$0")/.." && pwd)/target/release/pantoscope}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
P=$ROOT/presets
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
export XDG_RUNTIME_DIR=$W
cd "$W"
# Fixtures: a dataset, a simulated history, shards, spec variants.
"$BIN" synth --preset frame-flutter --seed 1 --out ds >/dev/null 2>&1
"$BIN" simulate --preset frame-flutter --set mu=-0.9 --t 1 --out hist >/dev/null 2>&1
printf '[atlas]\nname = "m"\npreset = "frame-flutter"\n[[axis]]\nparam = "mu"\nfrom = -1\nto = 0.2\ncount = 4\n[[axis]]\nparam = "a_mm"\nfrom = -10\nto = 10\ncount = 2\n[run]\nnonlinear = false\n' > m.toml
"$BIN" atlas m.toml --shard 0/2 --out s0 --quiet >/dev/null 2>&1
"$BIN" atlas m.toml --shard 1/2 --out s1 --quiet >/dev/null 2>&1
spec() { printf '[atlas]\nname = "b"\npreset = "frame-flutter"\n%b\n' "$1" > "$2"; }
A='[[axis]]\nparam = "mu"\nfrom = -1\nto = 0\ncount = 3\n'
spec "$A[run]\nt_s = 0.3" short.toml
spec "$A[run]\nt_s = 1e9" long.toml
spec "$A[run]\ndt_s = -1" negdt.toml
spec "$A[run]\ndt_s = 0.01" coarse.toml
spec '[[axis]]\nparam = "mu"\nfrom = 1\nto = 1\ncount = 5' empty.toml
spec '[[axis]]\nparam = "mu"\nfrom = -1\nto = 1\ncount = 0' zero.toml
spec '[[axis]]\nparam = "spam"\nfrom = -1\nto = 1\ncount = 3' spam.toml
spec '[[axis]]\nparam = "ks"\nfrom = -1\nto = 1e7\ncount = 3\nspacing = "log"' logneg.toml
spec "[fixed]\nmu = -0.5\n$A" fixedaxis.toml
spec '[[axis]]\nparam = "stribeck_a"\nfrom = 0\nto = 2\ncount = 3' nofric.toml
spec '[[axis]]\nparam = "mu"\nfrom = -1\nto = 1\ncount = 1000\n[[axis]]\nparam = "a_mm"\nfrom = -1\nto = 1\ncount = 1000\n[[axis]]\nparam = "gamma"\nfrom = 0.5\nto = 1\ncount = 50' huge.toml
spec "$A[fixed]\nalpha = 1e15" stiff.toml
printf 'not toml [' > broken.toml
printf 'mu,a_mm,observed\nnan,0,stable\n' > nanpts.csv
printf 'mu,mu,observed\n-1,-1,stable\n' > duppts.csv
cp -r ds ds_passwd; sed -i 's|file = "campaign.csv"|file = "/etc/passwd"|' ds_passwd/dataset.toml
cp -r ds ds_up; sed -i 's|file = "campaign.csv"|file = "../../../../etc/passwd"|' ds_up/dataset.toml
cp -r ds ds_link; ln -s /etc/passwd ds_link/l.csv; sed -i 's|file = "campaign.csv"|file = "l.csv"|' ds_link/dataset.toml
cp -r ds ds_noise; sed -i 's|^mu = .*|mu = -3|' ds_noise/dataset.toml
cp -r ds ds_dup; sed -i '1s/^mu,/mu,mu,/; 2,$s/^\([^,]*\),/\1,\1,/' ds_dup/campaign.csv
cp -r ds ds_zero; awk -F, 'NR==1{print;next}{print $1",0,0"}' ds/frf.csv > ds_zero/frf.csv; head -1 ds_zero/frf.csv | grep -q magnitude && awk -F, 'NR==1{print;next}{print $1",0,"$3}' ds/frf.csv > ds_zero/frf.csv
awk -F, 'NR==1{for(i=1;i<=NF;i++) if($i=="joint_fz_n") c=i; print; next}{$c=0; print}' OFS=, hist/history.csv > zerofz.csv
cp -r s1 t1; sed -i '2s/^\([0-9]*\),[^,]*,/\1,99.0,/' t1/atlas.csv
cp -r s1 t2; awk -F, 'NR==2{$4="abc"}1' OFS=, s1/atlas.csv > t2/atlas.csv
spec "[fixed]\nframe_elastic = false\n$A" rigid.toml
printf '[atlas]\nname = "m"\npreset = "frame-flutter"\n[fixed]\nframe_elastic = false\n[[axis]]\nparam = "mu"\nfrom = -1\nto = 0.2\ncount = 4\n[[axis]]\nparam = "a_mm"\nfrom = -10\nto = 10\ncount = 2\n[run]\nnonlinear = false\n' > mr.toml
"$BIN" atlas mr.toml --shard 1/2 --out r1 --quiet >/dev/null 2>&1
printf 'x' > afile
printf '[atlas]\nname = "rf"\npreset = "rail-thesis-1dof"\n[[axis]]\nparam = "speed_m_per_s"\nfrom = 10\nto = 20\ncount = 2\n[[axis]]\nparam = "k_support_n_per_m"\nfrom = 1e11\nto = 2e11\ncount = 2\n' > railfail.toml
printf '[tolerance]\nname = "b"\ndesign = "frame-flutter"\n[[param]]\nparam = "ks"\ndist = "normal"\nsigma = -1\n' > badtol.toml
printf '[tolerance]\nname = "c"\ndesign = "frame-flutter"\n[[param]]\nparam = "ks"\ndist = "normal"\npercent = 5\n[[param]]\nparam = "kw"\ndist = "normal"\npercent = 5\n[[correlation]]\nparams = ["ks", "kw"]\nrho = 0.5\n' > corrtol.toml
# Issue 28: a pipe and a sparse 2 GB file in a dataset, a foreign file as a spec, a pair
# correlated twice, too few base points, zero spreads, a spread that fails every unit, a dangling --out link.
cp -r ds ds_fifo; rm ds_fifo/campaign.csv; mkfifo ds_fifo/campaign.csv
cp -r ds ds_big; rm ds_big/campaign.csv; truncate -s 2G ds_big/campaign.csv
mkfifo fifo.toml
printf 'root:x:0:0:root:/root:/bin/bash\n' > passwd
tolspec() { printf '[tolerance]\nname = "t"\ndesign = "frame-flutter:mu=-0.62"\nsamples = %s\n[[param]]\nparam = "ks_n_per_m"\ndist = "normal"\n%s\n[[param]]\nparam = "gamma"\ndist = "normal"\npercent = %s\n%b' "$1" "$2" "$3" "$4" > "$5"; }
tolspec 64 'percent = 5' 5 '[[correlation]]\nparams = ["ks_n_per_m", "gamma"]\nrho = 0.5\n[[correlation]]\nparams = ["gamma", "ks_n_per_m"]\nrho = -0.5\n' twice.toml
tolspec 2 'percent = 5' 5 '' few.toml
tolspec 64 'percent = 0' 0 '' zerospread.toml
tolspec 64 'sigma = 1e300' 5 '' hugespread.toml
ln -s nowhere dangling
# Issue 28 item 10: a response beyond any transducer, histories too short to read, an axis a
# lumped pantograph does not respond to.
cp -r ds ds_hugefrf; awk -F, 'NR==5{$2="1e308"}1' OFS=, ds/frf.csv > ds_hugefrf/frf.csv
cp -r ds ds_short1; head -2 ds/run_kb.csv > ds_short1/run_kb.csv
cp -r ds ds_short10; head -11 ds/run_kb.csv > ds_short10/run_kb.csv
printf '[atlas]\nname = "r"\npreset = "rail-thesis-1dof"\n[[axis]]\nparam = "mu"\nfrom = -1\nto = 0\ncount = 2\n' > railmu.toml
printf '[atlas]\nname = "s"\npreset = "single-mass-thesis"\n[[axis]]\nparam = "mu"\nfrom = -1\nto = 0\ncount = 2\n' > lumpedmu.toml
# Issue 28 item 7: trigger and tolerance shards (a tiny map each), tampered copies (one under
# its old checksum, one with the manifest's checksum rewritten so that the row check must
# catch it), and kinds mixed.
printf '[atlas]\nname = "tg"\npreset = "frame-flutter"\n[fixed]\ngamma = 0.2\n[[axis]]\nparam = "mu"\nfrom = -2.6\nto = -2.3\ncount = 3\n[[axis]]\nparam = "ks"\nfrom = 3e5\nto = 1e6\ncount = 2\n[run]\nt_s = 2.0\n' > tg.toml
for i in 0 1; do "$BIN" trigger tg.toml --rungs 3 --bisect 1 --backend cpu --shard $i/2 --out g$i --quiet >/dev/null 2>&1; done
cp -r g1 gt; sed -i '2s/^\([0-9]*,[^,]*,[^,]*\),[^,]*,/\1,-3.5,/' gt/trigger.csv
cp -r g1 gr; sed -i '2s/^\([0-9]*,[^,]*,[^,]*\),[^,]*,/\1,5.0,/' gr/trigger.csv
sed -i "s/$(sha256sum g1/trigger.csv | cut -d' ' -f1)/$(sha256sum gr/trigger.csv | cut -d' ' -f1)/" gr/.pantoscope-manifest.json
printf '[tolerance]\nname = "tm"\nsweep = "m.toml"\nsamples = 8\n[[param]]\nparam = "ks"\ndist = "normal"\npercent = 5\n' > tm.toml
for i in 0 1; do "$BIN" tolerance tm.toml --shard $i/2 --out q$i --quiet >/dev/null 2>&1; done
cp -r q1 qr; awk -F, 'NR==2{$9="0.5"}1' OFS=, q1/probability.csv > qr/probability.csv
sed -i "s/$(sha256sum q1/probability.csv | cut -d' ' -f1)/$(sha256sum qr/probability.csv | cut -d' ' -f1)/" qr/.pantoscope-manifest.json
sed 's/samples = 8/samples = 8\nseed = 2/' tm.toml > tm2.toml

INPUTS=(
"diagnose --data ds_fifo --out o"
"diagnose --data ds_big --out o"
"atlas fifo.toml --out o"
"atlas passwd --out o"
"tolerance twice.toml --out o"
"sensitivity few.toml --out o"
"sensitivity zerospread.toml --out o"
"tolerance hugespread.toml --out o"
"frf --preset frame-flutter --points 16 --out dangling"
"diagnose-bench --seeds 0"
"trigger $P/atlas-trigger-mu-ks.toml --from-mm 1e-300 --to-mm 1e-299 --out o"
"tolerance nonexistent.toml --out o"
"tolerance broken.toml --out o"
"tolerance badtol.toml --out o"
"tolerance $P/tolerance-design.toml --samples 0 --out o"
"tolerance $P/tolerance-design.toml --shard 0/2 --out o"
"sensitivity $P/tolerance-mu-gamma.toml --out o"
"sensitivity corrtol.toml --out o"
"sensitivity $P/tolerance-design.toml --bootstrap -1 --out o"
"trigger m.toml --rungs 1 --out o"
"trigger m.toml --from-mm 0 --out o"
"trigger m.toml --dip-at-s 100 --out o"
"criticality --design frame-flutter --width 2 --out o"
"criticality --design frame-flutter --side both --out o"
"criticality --design frame-flutter:frame_elastic=false --out o"
"criticality --sweep $P/atlas-mu-ks.toml --points 0 --out o"
"criticality --out o"
"compare frame-flutter double-mass --sweep $P/atlas-mu-a.toml --linear-only --tolerance $P/tolerance-design.toml --out o"
"modes --preset frame-flutter --set mu=nan"
"modes --preset frame-flutter --set mu=9"
"modes --preset frame-flutter --set ks=-1"
"modes --preset frame-flutter --set kh_n_per_m=1e308"
"modes --preset frame-flutter --set mh_kg=1e-300"
"modes --preset frame-flutter --set mh_kg=1e308"
"modes --preset frame-flutter --set alpha=1e15"
"modes --preset frame-flutter --set speed=0 --set mu=-0.5"
"modes --preset frame-flutter --set spam=1"
"modes --preset frame-flutter --set mu"
"modes --preset frame-flutter --set frame_elastic=maybe"
"modes --preset nonexistent"
"modes --preset broken.toml"
"boundary --preset frame-flutter --tol 1e-17"
"boundary --preset frame-flutter --tol -1"
"boundary --preset frame-flutter --mu-max 0"
"boundary --preset frame-flutter --mu-max 1e308"
"frf --preset frame-flutter --points 100000000 --out o"
"frf --preset frame-flutter --points 3 --out o"
"frf --preset frame-flutter --fmin -1 --out o"
"frf --preset frame-flutter --fmin 10 --fmax 1 --out o"
"frf --preset frame-flutter --out afile"
"track --preset frame-flutter --param ks --from -1 --to 1e7 --out o"
"track --preset frame-flutter --param spam --from 0 --to 1 --out o"
"track --preset frame-flutter --param mu --from -1 --to 1 --steps 0 --out o"
"simulate --preset frame-flutter --set mu=-1.2 --t 0.3 --out o"
"simulate --preset frame-flutter --dt -1e-4 --out o"
"simulate --preset frame-flutter --dt 0 --out o"
"simulate --preset frame-flutter --t 1e9 --out o"
"simulate --preset frame-flutter --kick 5 --out o"
"simulate --preset frame-flutter --set rayleigh_a1_s=1e6 --out o"
"simulate --preset frame-flutter --set alpha=1e11 --out o"
"simulate --preset single-mass-thesis --set wire_amplitude_mm=1 --set wire_wavelength_m=0.004 --out o"
"scan --preset frame-flutter --from -1 --to 0 --count 3 --t 0.2 --backend cpu --out o"
"scan --preset frame-flutter --from -1 --to 0 --count 1 --backend cpu --out o"
"scan --preset frame-flutter --from -1 --to 0 --count 10000000 --backend cpu --out o"
"scan --preset frame-flutter --param spam --from -1 --to 0 --count 3 --backend cpu --out o"
"scan --preset frame-flutter --from -1 --to 9 --count 3 --backend cpu --out o"
"scan --preset frame-flutter --from -1 --to 0 --count 3 --backend gpu --precision f64 --out o"
"bench --variants 100000000"
"bench --variants 0"
"bench --steps 5"
"atlas short.toml --backend cpu --out o"
"atlas long.toml --backend cpu --out o"
"atlas negdt.toml --backend cpu --out o"
"atlas coarse.toml --backend cpu --out o"
"atlas empty.toml --out o"
"atlas zero.toml --out o"
"atlas spam.toml --out o"
"atlas logneg.toml --out o"
"atlas fixedaxis.toml --out o"
"atlas nofric.toml --out o"
"atlas huge.toml --out o"
"atlas broken.toml --out o"
"atlas missing.toml --out o"
"atlas m.toml --shard -1/2 --out o"
"atlas m.toml --shard 2/2 --out o"
"atlas m.toml --shard x --out o"
"atlas m.toml --measured nanpts.csv --out o"
"atlas m.toml --measured duppts.csv --out o"
"atlas m.toml --measured missing.csv --out o"
"merge m.toml s0 s1 --out s0"
"merge m.toml s0 r1 --out o"
"merge m.toml s0 t1 --out o"
"merge m.toml s0 t2 --out o"
"merge m.toml s0 --out o"
"merge m.toml s0 missing --out o"
"merge tg.toml g0 gt --out o"
"merge tg.toml g0 gr --out o"
"merge tg.toml g0 --out o"
"merge tg.toml g0 s1 --out o"
"merge m.toml g0 g1 --out o"
"merge tm.toml q0 qr --out o"
"merge tm2.toml q0 q1 --out o"
"merge m.toml q0 q1 --out o"
"merge tm.toml q0 g1 --out o"
"compare frame-flutter frame-flutter:spam=1 --sweep m.toml --out o"
"compare frame-flutter frame-flutter:ks=1e7 --sweep short.toml --out o"
"rail --preset rail-thesis-1dof --speed 400000 --out o"
"rail --preset rail-thesis-1dof --speed -10 --out o"
"rail --preset rail-thesis-1dof --speed 0 --out o"
"rail --preset rail-thesis-1dof --dt 1e-2 --out o"
"rail --preset rail-thesis-1dof --set n_spans=1 --out o"
"rail --preset rail-thesis-1dof --set run_in_spans=11 --out o"
"rail --preset nonexistent --out o"
"mu-estimate --history zerofz.csv"
"mu-estimate --history missing.csv"
"mu-estimate --data missing"
"synth --preset frame-flutter --noise 1e308 --seed 1 --out o"
"synth --preset frame-flutter --noise 1000 --seed 1 --out o"
"synth --preset frame-flutter --noise -1 --seed 1 --out o"
"synth --preset frame-flutter --effect spam=1 --seed 1 --out o"
"synth --preset frame-flutter --effect stribeck --seed 1 --out o"
"synth --preset double-mass --effect contact_offset=10 --seed 1 --out o"
"replay --data ds_passwd --out o"
"replay --data ds_up --out o"
"replay --data ds_link --out o"
"replay --data ds_noise --out o"
"replay --data ds_dup --out o"
"replay --data ds_zero --out o"
"replay --data missing --out o"
"diagnose --data ds_passwd --out o"
"diagnose --data ds --frame-template double-mass --out o"
"diagnose-bench --scenario spam"
"replay --data ds_hugefrf --out o"
"replay --data ds_short1 --out o"
"replay --data ds_short10 --out o"
"atlas railmu.toml --out o"
"atlas lumpedmu.toml --out o"
"rail --preset rail-thesis-1dof --set wire_amplitude_mm=100 --set wire_wavelength_m=0.001 --out o"
"frf --preset frame-flutter --fmin 1e-300 --fmax 1e300 --out o"
"track --preset frame-flutter --from=-1 --to=0 --plot-fmax=-5 --out o"
"track --preset frame-flutter --from=-1 --to=0 --plot-fmax=nan --out o"
"track --preset frame-flutter --from=-1 --to=0 --plot-fmax=1e-300 --out o"
"criticality --design frame-flutter --width 1e-300 --out o"
"trigger m.toml --dip-s 1e-300 --out o"
"boundary --preset frame-flutter --mu-max 1e300"
"rail --preset rail-thesis-1dof --dt 1e-300 --out o"
)
declare -A N
for k in ok panic hang accepted code unclear partial; do N[$k]=0; done
for line in "${INPUTS[@]}"; do
  rm -rf o
  read -ra args <<< "$line"
  timeout 60 "$BIN" "${args[@]}" > out.txt 2> err.txt; rc=$?
  class=ok
  if [ $rc -eq 124 ]; then class=hang
  elif grep -q panicked err.txt || [ $rc -eq 101 ] || [ $rc -gt 128 ]; then class=panic
  elif [ $rc -eq 0 ]; then class=accepted
  elif [ $rc -ne 2 ]; then class=code
  elif ! grep -q '^error: ' err.txt || grep -qE '[0-9.]{25,}' err.txt; then class=unclear
  elif [ -e o ] || ls -a | grep -q '\.partial-'; then class=partial
  fi
  N[$class]=$((N[$class] + 1))
  if [ $class != ok ]; then echo "$class (exit $rc): $line :: $(head -c 200 err.txt)"; fi
done
echo "inputs ${#INPUTS[@]}: refused clearly ${N[ok]}, panics ${N[panic]}, hangs ${N[hang]}, silent acceptances ${N[accepted]}, other exit codes ${N[code]}, unclear messages ${N[unclear]}, partial outputs ${N[partial]}"
