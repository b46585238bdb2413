#!/bin/bash
# Plant each of the four bugs the audit of issue 12 found surviving the suite, run the
# tests that should now see it, and restore the file (docs/mutants-2.md shows the output).
cd "$(dirname "$0")/.."
plant() { # file sed-expr tests...
  f=$1; e=$2; shift 2
  cp $f "$f.planted-bak"; trap "mv \"$f.planted-bak\" $f" INT TERM; sed -i "$e" $f
  if git diff --quiet $f; then echo "NOT PLANTED: $f"; mv "$f.planted-bak" $f; return; fi
  echo "== planted in $f: $(git diff -U0 $f | grep '^+[^+]' | head -1)"
  INSTA_UPDATE=no cargo test -q --no-fail-fast "$@" 2>&1 | grep -E "^test .* FAILED|^    [a-z_:]+$|test result: FAILED" | sort -u | head -8
  mv "$f.planted-bak" $f
}
plant src/backend/sim.rs 's/let battery_v = self.config.battery_v;/let battery_v = PAPER_BATTERY_V;/' --test options --test labs --test mutation_kills_2
plant src/import.rs 's|AngleUnit::Rad => 180.0 / std::f64::consts::PI,|AngleUnit::Rad => 1.0,|' --lib --test options --test mutation_kills
plant src/tui/app/results.rs 's/position(|r| r.rule == TuningRule::ZnPid)/position(|r| r.rule == TuningRule::ZnPi)/' --test keys --test tui
plant src/experiment/speed_reg.rs 's/self.free_speed.add(r.speed_dps);/self.free_speed.add(r.actual_pwm_pct);/' --test json_keys --test labs
git diff --stat
