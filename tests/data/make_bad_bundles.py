"""Writes the shared cell-model bundle cases read by tests/cpp/model/bad_bundles_test.cc and
tests/python/test_model.py: good_bundle/cell_model.json (valid) and bad_bundles/NAME.json,
each one change away from it, with bad_bundles/index.json giving the fragment the
validator's error must contain. Run from the repo root: python tests/data/make_bad_bundles.py
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
K, C = 3, 3


def good() -> dict:
    counts = [
        [
            [
                [0 if nxt == cur else 1 + (prv + cls + nxt) % 3 for nxt in range(K)]
                for cls in range(C)
            ]
            for cur in range(K)
        ]
        for prv in range(K + 1)
    ]
    return {
        "schema_version": 1,
        "hrc_version": "0.1.0",
        "source": {"inputs": ["demo.txt"], "fps": 30.0, "frames_used": 900, "frames_skipped": 12},
        "skts": [
            {
                "mean": [-0.4, 0.2, 0.8],
                "covariance": [[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.03]],
                "access_radius": 2.5,
                "station": "WS1",
                "weight": 0.5,
            },
            {
                "mean": [0.0, -0.1, 0.8],
                "covariance": [[0.01, 0.001, 0.0], [0.001, 0.01, 0.0], [0.0, 0.0, 0.01]],
                "access_radius": 3.0,
                "station": None,
                "weight": 0.3,
            },
            {
                "mean": [0.5, 0.4, 0.7],
                "covariance": [[0.004, 0.0, 0.0], [0.0, 0.004, 0.0], [0.0, 0.0, 0.004]],
                "access_radius": 2.0,
                "station": "Storage",
                "weight": 0.2,
            },
        ],
        "tracker": {"hysteresis": 0.15, "min_dwell_s": 0.2, "max_gap_s": 0.5},
        "work_time": {
            "edges": [[0.8, 6.0], [1.5, 9.0], [0.5, 4.0]],
            "hmm": [
                {
                    "startprob": [0.5, 0.5],
                    "transmat": [[0.9, 0.1], [0.2, 0.8]],
                    "means": [0.1, 1.2],
                    "vars": [0.04, 0.09],
                },
                None,
                {"startprob": [1.0], "transmat": [[1.0]], "means": [0.7], "vars": [0.2]},
            ],
        },
        "markov": {"num_classes": C, "smoothing": 1.0, "counts": counts},
    }


def setter(*path_and_value):
    *path, value = path_and_value

    def change(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return change


def deleter(*path):
    def change(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return change


def cov(*diag):
    return [[diag[0], 0.0, 0.0], [0.0, diag[1], 0.0], [0.0, 0.0, diag[2]]]


# name: (change, fragment of the error). Seen disagreements between the old readers first.
CASES = {
    "string_mean": (setter("skts", 0, "mean", 1, "0.2"), "'skts[0].mean[1]' must be a number"),
    "max_gap_1e300": (setter("tracker", "max_gap_s", 1e300), "'tracker.max_gap_s' is 1e+300"),
    "hrc_version_null": (setter("hrc_version", None), "'hrc_version' must be a string, got null"),
    "covariance_1e300": (
        setter("skts", 0, "covariance", cov(1e300, 1e-3, 1e-3)),
        "'skts[0].covariance' has standard deviations",
    ),
    "self_transition": (
        setter("markov", "counts", 0, 1, 0, 1, 2.0),
        "'markov.counts[0][1][0][1]' is 2: a self-transition",
    ),
    # shapes and types
    "schema_version_missing": (deleter("schema_version"), "'schema_version' is missing"),
    "schema_version_newer": (setter("schema_version", 2), "newer than this reader's 1"),
    "schema_version_float": (setter("schema_version", 1.5), "'schema_version' must be an integer"),
    "hrc_version_empty": (setter("hrc_version", ""), "'hrc_version' must be a non-empty string"),
    "source_not_object": (setter("source", [1, 2]), "'source' must be an object"),
    "skts_empty": (setter("skts", []), "'skts' must be a non-empty array"),
    "skt_not_object": (setter("skts", 1, "oops"), "'skts[1]' must be an object"),
    "mean_missing": (deleter("skts", 0, "mean"), "'skts[0].mean' is missing"),
    "mean_two_entries": (
        setter("skts", 0, "mean", [0.0, 0.0]),
        "'skts[0].mean' must have 3 entries, has 2",
    ),
    "covariance_missing": (deleter("skts", 1, "covariance"), "'skts[1].covariance' is missing"),
    "weight_string": (setter("skts", 0, "weight", "heavy"), "'skts[0].weight' must be a number"),
    "station_unknown": (setter("skts", 1, "station", "WS9"), "'skts[1].station' is 'WS9'"),
    "tracker_missing_key": (deleter("tracker", "max_gap_s"), "'tracker.max_gap_s' is missing"),
    "num_classes_missing": (deleter("markov", "num_classes"), "'markov.num_classes' is missing"),
    "num_classes_mismatch": (
        setter("markov", "num_classes", 7),
        "'markov.counts[0][0]' must have length 7",
    ),
    "counts_missing": (deleter("markov", "counts"), "'markov.counts' is missing"),
    "counts_wrong_shape": (
        setter("markov", "counts", [[1.0]]),
        "'markov.counts' must have length 4",
    ),
    "hmm_missing": (deleter("work_time", "hmm"), "'work_time.hmm' is missing"),
    "hmm_transmat_missing": (
        deleter("work_time", "hmm", 0, "transmat"),
        "'work_time.hmm[0].transmat' is missing",
    ),
    "hmm_transmat_not_square": (
        setter("work_time", "hmm", 0, "transmat", [[1.0], [1.0]]),
        "'work_time.hmm[0].transmat[0]' must have 2 entries",
    ),
    "edges_row_missing": (
        lambda d: d["work_time"]["edges"].pop(),
        "'work_time.edges' must have one row per SKT (3)",
    ),
    # plausibility bounds
    "covariance_tiny": (
        setter("skts", 0, "covariance", cov(1e-10, 1e-3, 1e-3)),
        "'skts[0].covariance' has standard deviations 1e-05..",
    ),
    "covariance_not_positive": (
        setter("skts", 0, "covariance", cov(0.01, -0.01, 0.01)),
        "'skts[0].covariance' must be positive definite",
    ),
    "covariance_asymmetric": (
        setter("skts", 0, "covariance", 0, 1, 0.005),
        "'skts[0].covariance' must be symmetric",
    ),
    "mean_far": (
        setter("skts", 1, "mean", [1000.0, 0.0, 0.0]),
        "'skts[1].mean' is 1000 m from the cell origin",
    ),
    "access_radius_zero": (
        setter("skts", 1, "access_radius", 0),
        "'skts[1].access_radius' is 0, must be in (0, 10]",
    ),
    "access_radius_huge": (
        setter("skts", 0, "access_radius", 1e300),
        "'skts[0].access_radius' is 1e+300",
    ),
    "weight_above_one": (setter("skts", 2, "weight", 1.5), "'skts[2].weight' is 1.5"),
    "hysteresis_5": (
        setter("tracker", "hysteresis", 5.0),
        "'tracker.hysteresis' is 5, must be in [0, 1]",
    ),
    "min_dwell_negative": (setter("tracker", "min_dwell_s", -0.1), "'tracker.min_dwell_s' is -0.1"),
    "min_dwell_two_hours": (
        setter("tracker", "min_dwell_s", 7200.0),
        "'tracker.min_dwell_s' is 7200, must be in [0, 3600) s",
    ),
    "max_gap_zero": (setter("tracker", "max_gap_s", 0.0), "'tracker.max_gap_s' is 0"),
    "edges_descending": (
        lambda d: d["work_time"]["edges"][0].reverse(),
        "'work_time.edges[0]' must be strictly ascending",
    ),
    "edge_zero": (setter("work_time", "edges", 1, 0, 0.0), "'work_time.edges[1][0]' is 0 s"),
    "edge_1e300": (setter("work_time", "edges", 0, 1, 1e300), "'work_time.edges[0][1]' is 1e+300"),
    "startprob_not_summing": (
        setter("work_time", "hmm", 0, "startprob", [0.9, 0.9]),
        "'work_time.hmm[0].startprob' must be non-negative and sum to 1",
    ),
    "transmat_row_not_stochastic": (
        setter("work_time", "hmm", 0, "transmat", 1, [0.5, 0.2]),
        "'work_time.hmm[0].transmat[1]' must be non-negative",
    ),
    "hmm_var_zero": (
        setter("work_time", "hmm", 2, "vars", [0.0]),
        "'work_time.hmm[2].vars' must be 1 positive",
    ),
    "counts_negative": (
        setter("markov", "counts", 3, 2, 1, 0, -1.0),
        "'markov.counts[3][2][1][0]' must be a finite count >= 0",
    ),
    "smoothing_negative": (setter("markov", "smoothing", -1.0), "'markov.smoothing' must be"),
    "num_classes_one": (
        lambda d: (
            d["markov"].update(num_classes=1),
            d["work_time"].update(edges=[[], [], []]),
            d["markov"].update(
                counts=[
                    [[[0.0 if n == c else 1.0 for n in range(K)]] for c in range(K)]
                    for _ in range(K + 1)
                ]
            ),
        ),
        "'markov.num_classes' must be >= 2",
    ),
}
# Texts that are not JSON documents of a bundle at all.
TEXTS = {
    "top_level_array": ("[1, 2]", "'(top level)' must be an object"),
    "truncated": ('{"schema_version": 1, "skts": [', "not valid JSON"),
    "nan_literal": (None, "not valid JSON"),
    "nested_too_deep": ("[" * 100 + "]" * 100, "JSON nested too deeply"),
}


def main() -> None:
    doc = good()
    (HERE / "good_bundle" / "cell_model.json").write_text(json.dumps(doc, indent=1) + "\n")
    out = HERE / "bad_bundles"
    out.mkdir(exist_ok=True)
    index = {}
    for name, (change, fragment) in CASES.items():
        bad = copy.deepcopy(doc)
        change(bad)
        (out / f"{name}.json").write_text(json.dumps(bad) + "\n")
        index[name] = fragment
    for name, (text, fragment) in TEXTS.items():
        if text is None:  # NaN: Python's json writes it, JSON has no such number
            text = json.dumps(doc).replace('"access_radius": 2.5', '"access_radius": NaN', 1)
        (out / f"{name}.json").write_text(text + "\n")
        index[name] = fragment
    (out / "index.json").write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
