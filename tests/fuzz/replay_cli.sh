#!/bin/bash
# CTest case fuzz.cli_replay (registered in CMakeLists.txt): every checked-in loader input
# under tests/fuzz/ through the command itself, as a user would pass it:
#   replay_cli.sh TILTOPT SOURCE_DIR WORKDIR
# An input is YAML text, optionally followed by a line "---set" and one KEY=VALUE per line
# (tests/support/loader_fuzz.h); the YAML goes to a file, each override becomes a --set.
# Configs go through `tiltopt check`, problems through `tiltopt gradient-check` (the cheapest
# commands that load them). Allowed: exit 0 (accepted), 1 (loaded, a condition or gradient
# check fails) and 2 (rejected, with a message naming the file). Anything else fails: a
# crash or signal, exit 3 or above, a sanitizer report, an uncaught exception, no message.
set -u
tiltopt=$1 source_dir=$2 work=$3
rm -rf "$work" && mkdir -p "$work" || exit 1
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# replay KIND FILE: run the command of KIND on the input FILE.
replay() {
  local kind=$1 input=$2 name yaml overrides=() line code
  name=$(basename "$input" .yaml)
  yaml="$work/$kind-$name.yaml"
  # The YAML part (up to a line ---set), then the overrides (one per line after it).
  awk '/^---set$/ { exit } { print }' "$input" >"$yaml"
  while IFS= read -r line; do
    [ -n "$line" ] && overrides+=(--set "$line")
  done < <(awk 'found { print } /^---set$/ { found = 1 }' "$input")
  local command=(check "$yaml")
  # A problem's relative base: resolves against its own folder; the shipped problems name
  # configs under ../configs, so put the problem where they would find them.
  if [ "$kind" = problem ]; then
    mkdir -p "$work/problems" && mv "$yaml" "$work/problems/" && yaml="$work/problems/$(basename "$yaml")"
    ln -sfn "$source_dir/configs" "$work/configs"
    command=(gradient-check "$yaml")
  fi
  timeout 300 "$tiltopt" "${command[@]}" "${overrides[@]}" >"$yaml.out" 2>"$yaml.err"
  code=$?
  if [ $code -gt 2 ]; then
    fail "$input: exit $code ($(tail -5 "$yaml.err"))"
  elif grep -qE "Sanitizer|runtime error:|terminate called" "$yaml.err"; then
    fail "$input: $(grep -m3 -E "Sanitizer|runtime error:|terminate called" "$yaml.err")"
  elif [ $code = 2 ] && ! grep -q "$(basename "$yaml")\|--set" "$yaml.err"; then
    fail "$input: rejected without naming the file or --set: $(head -3 "$yaml.err")"
  else
    echo "ok (exit $code): $input"
  fi
}

count=0
for kind in config problem; do
  for input in "$source_dir/tests/fuzz/$kind"/*; do
    [ -f "$input" ] || continue
    replay "$kind" "$input"
    count=$((count + 1))
  done
done
[ $count -gt 0 ] || fail "no inputs under $source_dir/tests/fuzz"
echo "$count inputs, $failures failures"
[ $failures = 0 ]
