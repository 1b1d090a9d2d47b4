#!/usr/bin/env bash
# Prints the shape of the source tree: lines per module (core, LCM side, tests) and the longest
# functions (ctags), for docs/BENCHMARKS.md. Usage: bench/code_shape.sh [N longest]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-12}
count() { if [ $# -eq 0 ]; then echo 0; else cat "$@" | wc -l; fi; }
printf '%-22s %8s %8s %8s\n' module core lcm_side tests
for d in common lcm modules/*; do
  [ -d "$d" ] || continue
  mapfile -t all < <(find "$d" \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) -not -path '*/tests/*' | sort)
  mapfile -t tests < <(find "$d" -path '*/tests/*' \( -name '*.cpp' -o -name '*.hpp' \) | sort)
  core=(); side=()
  for f in "${all[@]}"; do
    case "$f" in
      */app/*|*/node.cpp|*/node.hpp|*/driver_node.*) side+=("$f") ;;
      *) core+=("$f") ;;
    esac
  done
  printf '%-22s %8s %8s %8s\n' "$d" "$(count "${core[@]}")" "$(count "${side[@]}")" "$(count "${tests[@]}")"
done
echo
echo "longest functions (lines, outside tests):"
git ls-files '*.cpp' '*.hpp' | grep -v '/tests/' | xargs ctags --languages=C++ --fields=+ne --kinds-C++=f -o - 2>/dev/null |
  awk -F'\t' '{l=0; e=0; for(i=1;i<=NF;i++){if($i~/^line:/)l=substr($i,6); if($i~/^end:/)e=substr($i,5)}; if(e>0) print e-l+1, $2 ":" l, $1}' |
  sort -rn | head -n "$n"
