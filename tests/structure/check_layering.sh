#!/usr/bin/env bash
# The layering check (docs/DECISIONS.md 31 and 74): a module's core never includes LCM. Fails,
# naming the file, the line and the include, when a source outside the LCM side of the tree
# includes liblcm (<lcm/...>), our LCM layer ("gcslam/lcm/...") or a generated message header
# ("gcslam/<name>_t.hpp"). The LCM side is: lcm/, every module's node (node.* and *_node.*),
# its app/ and tests/, and modules/runtime (the top of the layering).
#   tests/structure/check_layering.sh [SOURCE_DIR]
set -euo pipefail
top=${1:-$(cd "$(dirname "$0")/../.." && pwd)}
cd "$top"
pattern='^[[:space:]]*#[[:space:]]*include[[:space:]]*[<"](lcm/|gcslam/lcm/|gcslam/[a-z0-9_]+_t\.hpp)'
checked=0
bad=0
while IFS= read -r f; do
  case "$f" in
    modules/runtime/*|*/app/*|*/tests/*|*/node.cpp|*/node.hpp|*_node.cpp|*_node.hpp) continue ;;
  esac
  checked=$((checked + 1))
  if hits=$(grep -nE "$pattern" "$f"); then
    while IFS= read -r h; do
      echo "$f:${h%%:*}: a core includes LCM: ${h#*:}" >&2
      bad=$((bad + 1))
    done <<< "$hits"
  fi
done < <(find common modules -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) | sort)
if [ "$checked" -eq 0 ]; then
  echo "check_layering: no core source found under $top (wrong folder?)" >&2
  exit 1
fi
if [ "$bad" -gt 0 ]; then
  echo "check_layering: $bad LCM include(s) in module cores; the LCM side is node.*, app/ and modules/runtime" >&2
  exit 1
fi
echo "check_layering: $checked core sources, none includes LCM"
