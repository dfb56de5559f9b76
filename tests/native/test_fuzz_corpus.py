"""The fuzz target (tests/fuzz/fuzz_kdcast.py) in the normal test run: every case of the committed
seed corpus is replayed, then the fuzzer runs briefly from a fixed seed.

KDCAST_FUZZ_SECONDS sets the fuzzing time (default 20 s; scripts/sanitize.sh uses less). For a
long run on demand: python tests/fuzz/fuzz_kdcast.py --seconds 3600 --seed <any>.
"""
import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
FUZZ = os.path.join(HERE, "..", "fuzz")
sys.path.insert(0, FUZZ)

import fuzz_kdcast  # noqa: E402

CORPUS = os.path.join(FUZZ, "corpus")
CORPUS_FILES = fuzz_kdcast.corpus_files(CORPUS)


def test_seed_corpus_is_there():
    assert len(CORPUS_FILES) >= 10
    assert {os.path.basename(p)[:-4] for p in CORPUS_FILES} >= set(fuzz_kdcast.seed_corpus())


@pytest.mark.parametrize("path", CORPUS_FILES, ids=[os.path.basename(p) for p in CORPUS_FILES])
def test_corpus_case(path):
    fuzz_kdcast.check_case(fuzz_kdcast.load_case(path))


def test_fuzz_briefly(tmp_path):
    seconds = float(os.environ.get("KDCAST_FUZZ_SECONDS", "20"))
    result = fuzz_kdcast.fuzz(seconds, start_seed=0, failures=str(tmp_path), verbose=True)
    assert result["cases"] > 0


REGRESSIONS = os.path.join(FUZZ, "regressions")
REGRESSION_FILES = sorted(os.path.join(REGRESSIONS, n) for n in os.listdir(REGRESSIONS)
                          if n.endswith(".npz")) if os.path.isdir(REGRESSIONS) else []


# Minimal reproducers of bugs the fuzzer found and that were fixed: they must stay fixed. A new
# bug's reproducer can sit here as a strict xfail until its fix lands.
@pytest.mark.parametrize("path", REGRESSION_FILES, ids=[os.path.basename(p) for p in REGRESSION_FILES])
def test_fixed_bug_reproducer(path):
    assert fuzz_kdcast.main(["--known-bug", path]) == 0
