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


KNOWN = os.path.join(FUZZ, "known_bugs")
KNOWN_FILES = sorted(os.path.join(KNOWN, n) for n in os.listdir(KNOWN) if n.endswith(".npz")) if os.path.isdir(KNOWN) else []


@pytest.mark.xfail(strict=True, reason="known bugs found by the fuzzer (fuzz_kdcast.KNOWN_BUGS): the kd-tree and "
                                       "BruteForce disagree on these saved reproducers")
@pytest.mark.parametrize("path", KNOWN_FILES, ids=[os.path.basename(p) for p in KNOWN_FILES])
def test_known_bug_reproducer(path):
    assert fuzz_kdcast.main(["--known-bug", path]) == 0
