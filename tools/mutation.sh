#!/usr/bin/env bash
# Mutation testing of the core packages with mutmut, on demand (not in CI): see docs/mutation.md.
#
#   tools/mutation.sh [TARGET ...]
#
# TARGET is a core package (dynamics, models, control, sim, reference) or one module under
# src/pkm_pin (e.g. control/laws.py); default: all five packages, one after the other. Each
# target gets its own tests (the per-module selection below; never test_readme.py, whose
# numbers fail on any change and would "kill" every mutant without saying what broke).
#
# The project is copied to a scratch directory per target ($MUTATION_DIR, default
# /tmp/pkm_pin-mutation/<target>) and mutmut runs there, configured by a setup.cfg written into
# the copy: the repository (pyproject.toml included) is never touched and no mutants/ directory
# appears in it.
#
# Environment:
#   PYTHON         the interpreter with pkm_pin's dependencies and mutmut (default .venv/bin/python)
#   MUTATION_DIR   scratch root (default /tmp/pkm_pin-mutation)
#   MUTATION_JOBS  parallel mutant runs (default 1: the machine is shared)
#   MUTATION_TESTS override the test selection (space-separated paths relative to the repo)
#   MUTATION_TIMEOUT  stop a target after this many seconds (default: no limit)
#   MUTATION_SAMPLE   N: mutate a uniform random sample of N of the target's mutants (seed
#                     MUTATION_SEED, default 0) and report the score with its 95 % interval:
#                     minutes instead of the hours of a full run
#   MUTATION_RECHECK  set: re-run the survivors of the previous run in the scratch directory
#                     against the current tests (after adding tests for them), instead of a
#                     fresh run; the mutated source stays that run's snapshot
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHON="${PYTHON:-$ROOT/.venv/bin/python}"
MUTATION_DIR="${MUTATION_DIR:-/tmp/pkm_pin-mutation}"
JOBS="${MUTATION_JOBS:-1}"

# Per-package test selection: the tests that exercise each package's behaviour.
tests_for() {
    case "$1" in
        # Validation branches are tested in test_hardening/test_robots: without them every
        # check of an input is a "survivor" (control scored 62 % with the behaviour tests only).
        # test_mutation_<package>.py: the tests written against the survivors (issue 15).
        # A selection is pytest arguments, one per setup.cfg line: "--deselect NODEID" drops a
        # test. control: test_own_controller.py (control/imported.py) without its study on two
        # Dask workers, which cannot import mutmut's trampoline; sim: test_closed_loop_robots.py
        # (sim/generic_loop.py). Both were missing until session 7 (docs/mutation.md), as were
        # dynamics' test_third_party/test_closed_loop_robots (the generic Mechanism, 6d closures;
        # not the browser replay) and reference's test_gcode_corpus (not the tool's own run,
        # 8 s) and test_gcode_fuzz_ngc (not the 20 s deep O-block nesting).
        dynamics*)  echo "tests/test_plant.py tests/test_behaviour.py tests/test_spider4.py tests/test_hardening.py tests/test_compliance.py tests/test_mutation_dynamics.py tests/test_speed.py tests/test_contracts_physics.py tests/test_third_party.py tests/test_closed_loop_robots.py --deselect tests/test_closed_loop_robots.py::test_check_replay_of_a_collection_robot_renders_in_a_browser" ;;
        models*)    echo "tests/test_simplified.py tests/test_kinematics.py tests/test_behaviour.py tests/test_spider4.py tests/test_robots.py tests/test_urdf.py tests/test_compliance.py tests/test_reading.py tests/test_mutation_models.py" ;;
        control*)   echo "tests/test_controllers.py tests/test_behaviour.py tests/test_hardening.py tests/test_robots.py tests/test_reading.py tests/test_mutation_control.py tests/test_gearbox.py tests/test_contracts_wave2.py tests/test_own_controller.py --deselect tests/test_own_controller.py::test_docs_controller_runs_in_a_study_on_two_workers" ;;
        sim*)       echo "tests/test_controllers.py tests/test_behaviour.py tests/test_runs_fuzz.py tests/test_hardening.py tests/test_reading.py tests/test_mutation_sim.py tests/test_contracts_wiring.py tests/test_closed_loop_robots.py" ;;
        reference*) echo "tests/test_gcode.py tests/test_gcode_cam.py tests/test_gcode_fuzz.py tests/test_trajectory.py tests/test_retiming.py tests/test_behaviour.py tests/test_mutation_reference.py tests/test_gcode_words.py tests/test_gcode_linuxcnc.py tests/test_gcode_cycles.py tests/test_gcode_ngc.py tests/test_gcode_cutter_comp.py tests/test_contracts_gcode.py tests/test_contracts_wave2.py tests/test_gcode_corpus.py --deselect tests/test_gcode_corpus.py::test_the_tool_reports_a_change_and_exits_1 tests/test_gcode_fuzz_ngc.py --deselect tests/test_gcode_fuzz_ngc.py::test_deeply_nested_o_blocks_run" ;;
        *) echo "unknown target '$1': one of dynamics models control sim reference, or a module" \
               "under src/pkm_pin of them (e.g. control/laws.py)" >&2; return 2 ;;
    esac
}

"$PYTHON" -c "import mutmut" 2>/dev/null || {
    echo "mutmut is not installed for $PYTHON: $PYTHON -m pip install mutmut" >&2; exit 2; }
MUTMUT="$(dirname "$PYTHON")/mutmut"
[ -x "$MUTMUT" ] || { echo "no mutmut executable next to $PYTHON" >&2; exit 2; }

# mutmut runs a mutant's tests with -x in no particular order: a killed mutant costs every test
# before its first failing one. In the copy only, order each run fastest first (the durations of
# mutmut's own stats run), so that it stops at a cheap failing test.
add_order_hook() {
    cat >> "$1/conftest.py" <<'PY'


def pytest_collection_modifyitems(config, items):  # added by tools/mutation.sh (scratch copy only)
    import json
    import pathlib

    stats = pathlib.Path("mutmut-stats.json")  # mutmut runs the tests from mutants/
    if stats.is_file():
        duration = json.loads(stats.read_text()).get("duration_by_test", {})
        # Module by module (a module's fixtures are set up once), the quickest modules first.
        first = {}
        for item in items:
            d = duration.get(item.nodeid, 0.0)
            first[item.module.__name__] = min(first.get(item.module.__name__, d), d)
        items.sort(key=lambda item: (first[item.module.__name__], item.module.__name__,
                                     duration.get(item.nodeid, 0.0)))
    # A recheck deselects the current tests that fail on the snapshot's unmutated source.
    listed = pathlib.Path(__file__).with_name("mutation_deselect.txt")
    if listed.is_file():
        drop = set(listed.read_text().splitlines())
        gone = [item for item in items if item.nodeid in drop]
        if gone:
            config.hook.pytest_deselected(items=gone)
            items[:] = [item for item in items if item.nodeid not in drop]


def _record_failure(report, suffix=""):  # added by tools/mutation.sh: a recheck's snapshot run
    import os

    out = os.environ.get("PKM_PIN_MUTATION_FAILED")
    if out and report.failed:
        with open(out + suffix, "a") as f:
            f.write(report.nodeid + "\n")


def pytest_runtest_logreport(report):
    _record_failure(report)


def pytest_collectreport(report):  # a module that does not import
    _record_failure(report, ".collect")
PY
}

targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(dynamics models control sim reference)

for target in "${targets[@]}"; do
    target="${target#src/pkm_pin/}"
    [ -e "$ROOT/src/pkm_pin/$target" ] || { echo "no such package or module: src/pkm_pin/$target" >&2; exit 2; }
    tests="${MUTATION_TESTS:-$(tests_for "$target")}"
    work="$MUTATION_DIR/${target//\//_}"
    echo "== mutating src/pkm_pin/$target in $work; tests: $tests"
    run_args=()
    if [ -n "${MUTATION_RECHECK:-}" ]; then
        # Re-run only the survivors (and 'no tests') of the earlier run in $work against the
        # current tests: the source stays the snapshot that run copied.
        [ -d "$work/mutants" ] || { echo "no earlier run in $work to recheck" >&2; exit 2; }
        for d in "$work/tests" "$work/mutants/tests"; do
            rm -rf "$d"; cp -r "$ROOT/tests" "$d"; find "$d" -name __pycache__ -prune -exec rm -rf {} +
            add_order_hook "$d"
        done
        # Tests written after the snapshot may test code it does not have: mutmut stops when a
        # selected test fails on the unmutated source, so find those and deselect them in the
        # copied tests' conftest (not in setup.cfg: mutmut resets every earlier verdict when
        # its configuration changes).
        # (add_order_hook's conftest records the failing node ids, exact, spaces and all.)
        failed="$work/snapshot-failed.txt"
        rm -f "$failed" "$failed.collect"
        rc=0
        (cd "$work" && PYTHONPATH="$work/src" PKM_PIN_MUTATION_FAILED="$failed" "$PYTHON" -m \
            pytest -q -p no:cacheprovider $tests >"$work/snapshot-tests.log" 2>&1) || rc=$?
        if [ "$rc" -gt 1 ] || [ -s "$failed.collect" ]; then
            echo "the current tests do not run on the snapshot in $work (pytest status $rc;" \
                 "modules that do not import: $(tr '\n' ' ' < "$failed.collect" 2>/dev/null))." \
                 "See $work/snapshot-tests.log; draw a new sample instead of a recheck." >&2
            exit 2
        fi
        stale=()
        [ ! -s "$failed" ] || mapfile -t stale < "$failed"
        for d in "$work/tests" "$work/mutants/tests"; do
            printf '%s\n' "${stale[@]}" > "$d/mutation_deselect.txt"
        done
        [ ${#stale[@]} -eq 0 ] || echo "== ${#stale[@]} current test(s) fail on the snapshot's" \
            "unmutated source (written for later code), deselected: ${stale[*]}"
        # Survivors, "no tests", and "not checked" of the sample (an earlier recheck's mutants
        # whose verdicts mutmut reset, see below).
        [ -f "$work/sample.txt" ] || : > "$work/sample.txt"
        mapfile -t run_args < <(cd "$work" && "$MUTMUT" results --all true 2>/dev/null | awk -F': ' '
            BEGIN { while ((getline line < "sample.txt") > 0) if (line != "") {
                        sample[line] = 1; sampled = 1 } }
            { name = $1; sub(/^ +/, "", name) }
            $NF == "survived" || $NF == "no tests" || ($NF == "not checked" && sampled && (name in sample)) { print name }')
        echo "== rechecking ${#run_args[@]} survivors of the run in $work with the current tests"
        [ ${#run_args[@]} -gt 0 ] || continue
    else
        rm -rf "$work"
        mkdir -p "$work"
        # The copy mutmut works on: the package, its tests and the files they load (urdf/, tools/:
        # the compliant variants of test_compliance.py and the tools some tests run, docs/: the
        # controller test_own_controller.py copies from docs/controllers.md).
        cp -r "$ROOT/src" "$ROOT/tests" "$ROOT/urdf" "$ROOT/tools" "$ROOT/docs" "$ROOT/pyproject.toml" "$work/"
        rm -rf "$work/docs/_build"
        find "$work" -name __pycache__ -prune -exec rm -rf {} +
        case "$target" in
            *.py) pattern="src/pkm_pin/$target" ;;
            *)    pattern="src/pkm_pin/$target/*" ;;
        esac
        # mutmut reads [mutmut] of setup.cfg when pyproject.toml has no [tool.mutmut]: the
        # configuration lives in the copy only. source_paths is what mutmut puts on sys.path (its
        # mutants/src); only_mutate restricts the mutations to the target.
        {
            echo "[mutmut]"
            echo "source_paths = src"
            echo "only_mutate = $pattern"
            echo "also_copy ="
            echo "    urdf"
            echo "    tools"
            echo "    docs"
            echo "    tests"
            # Lines that only normalise an input, x = np.asarray(x, dtype=float): their one kind of
            # survivor is the dropped dtype, equivalent (numpy promotes in the arithmetic after).
            echo "do_not_mutate_patterns ="
            echo '    ^\s*(\w+) = np\.asarray\(\1, dtype=float\)\s*$'
            # A mutant that makes a test hang is stopped after 3 x (its tests' time + 1 s) x 2
            # of CPU (mutmut's default factor 15 let one run 10 min); it counts as detected.
            echo "timeout_multiplier = 3.0"
            echo "pytest_add_cli_args_test_selection ="
            for t in $tests; do echo "    $t"; done
            echo "pytest_add_cli_args ="
            echo "    -p"
            echo "    no:cacheprovider"
            echo "    -q"
        } > "$work/setup.cfg"
        add_order_hook "$work/tests"
        if [ -n "${MUTATION_SAMPLE:-}" ]; then
            # Generate the mutants and the test map only (a name that matches nothing stops mutmut
            # right after), then draw a uniform random sample of them with a fixed seed.
            (cd "$work" && unset PYTHONPATH && "$MUTMUT" run __pkm_pin_generate_only__ \
                >generate.log 2>&1 || true)
            mapfile -t run_args < <(cd "$work" && "$MUTMUT" results --all true 2>/dev/null \
                | sed -n -E 's/^ *([^ :]+): .*$/\1/p' | "$PYTHON" -c '
import random, sys
names = sorted(line.strip() for line in sys.stdin if line.strip())
random.Random(int(sys.argv[2])).shuffle(names)
print(f"{len(names)}", file=sys.stderr)
print("\n".join(sorted(names[:int(sys.argv[1])])))' "$MUTATION_SAMPLE" "${MUTATION_SEED:-0}" \
                2>"$work/population.txt")
            printf '%s\n' "${run_args[@]}" > "$work/sample.txt"
            echo "== a uniform random sample of ${#run_args[@]} of $(cat "$work/population.txt")" \
                 "mutants (seed ${MUTATION_SEED:-0}): $work/sample.txt"
            [ ${#run_args[@]} -gt 0 ] || { echo "no mutants generated: $work/generate.log" >&2; exit 2; }
        fi
    fi
    (
        cd "$work"
        unset PYTHONPATH  # mutmut itself puts mutants/src first on sys.path
        status=0
        start=$(date +%s)
        run_mutmut() {
            if [ -n "${MUTATION_TIMEOUT:-}" ]; then
                timeout "$MUTATION_TIMEOUT" "$MUTMUT" run --max-children "$JOBS" "$@" || return $?
            else
                "$MUTMUT" run --max-children "$JOBS" "$@" || return $?
            fi
        }
        run_mutmut "${run_args[@]}" >progress.log 2>&1 || status=$?
        if [ -n "${MUTATION_RECHECK:-}" ] && [ "$status" -eq 0 ]; then
            # mutmut 3.10 resets every verdict of the functions an edited test file covers (it
            # hashes the test files): those come back "not checked" from the run above. Run
            # them again (of the sample, if any), so a recheck keeps the killed ones it had.
            [ -f sample.txt ] || : > sample.txt
            mapfile -t reset_args < <("$MUTMUT" results --all true 2>/dev/null | awk -F': ' '
                BEGIN { while ((getline line < "sample.txt") > 0) if (line != "") {
                            sample[line] = 1; sampled = 1 } }
                { name = $1; sub(/^ +/, "", name) }
                $NF == "not checked" && (!sampled || (name in sample)) { print name }')
            if [ ${#reset_args[@]} -gt 0 ]; then
                echo "== ${#reset_args[@]} verdicts reset by mutmut for the edited test files: run again"
                run_mutmut "${reset_args[@]}" >>progress.log 2>&1 || status=$?
            fi
        fi
        minutes=$(( ($(date +%s) - start + 30) / 60 ))
        [ "$status" -eq 0 ] || echo "(mutmut run stopped with status $status; 124: MUTATION_TIMEOUT)"
        # The score: killed / all mutants ("no tests": no selected test reaches the mutant, so it
        # counts as a survivor; "not checked": the run stopped before it).
        # With a sample, over the sampled mutants only, with a 95 % Wilson interval.
        [ -f sample.txt ] || : > sample.txt
        "$MUTMUT" results --all true 2>/dev/null | awk -F': ' -v t="$target" -v m="$minutes" '
            BEGIN { while ((getline line < "sample.txt") > 0) if (line != "") {
                        sample[line] = 1; sampled = 1 } }
            { name = $1; sub(/^ +/, "", name) }
            sampled && !(name in sample) { next }
            { n[$NF]++; total++ }
            END { k = n["killed"] + n["timeout"]; p = total ? k / total : 0;
                  printf "== %s: %d of %d %smutants killed (%.1f %%) in %d min;", t, k, total,
                         sampled ? "sampled " : "", 100 * p, m;
                  for (s in n) printf " %s %d,", s, n[s]; printf "\n";
                  if (sampled && total) { z = 1.96; d = 1 + z * z / total;
                      c = (p + z * z / (2 * total)) / d;
                      h = z * sqrt(p * (1 - p) / total + z * z / (4 * total * total)) / d;
                      printf "== 95 %% interval of the score: %.1f-%.1f %%\n", 100 * (c - h), 100 * (c + h) } }'
        # Survivors (and timeouts, suspicious runs) only: killed mutants are not listed.
        if [ -s sample.txt ]; then
            "$MUTMUT" results --all true 2>/dev/null | awk -F': ' '
                BEGIN { while ((getline line < "sample.txt") > 0) sample[line] = 1 }
                { name = $1; sub(/^ +/, "", name) }
                (name in sample) && $NF != "killed"'
        else
            "$MUTMUT" results
        fi
    ) 2>&1 | tee "$work/report.txt"
    echo "== report: $work/report.txt (inspect a survivor: cd $work && $MUTMUT show <name>)"
done
