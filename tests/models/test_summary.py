from daa.config import preset
from daa.models.summary import paper_comparable, parameter_counts

PAPER_COUNTS = {  # exact: a change to any part's architecture shows here
    "language encoder (frozen)": 124_644_864,  # DeCLUTR-base = RoBERTa-base
    "gaze.backbone": 19_847_248, "gaze.attention": 4_535_041,
    "policy.backbone": 19_847_248, "policy.film": 10_064_672, "policy.tokens": 807_168,
    "policy.encoder": 85_056_000, "policy.decoder": 113_438_976, "policy.heads": 189_174,
}


def test_paper_preset_counts_each_part_exactly_and_about_350m_as_the_paper_counts():
    counts = parameter_counts(preset("paper"))
    assert {k: v for k, v in counts.items() if k != "total"} == PAPER_COUNTS
    assert paper_comparable(counts) == 354_048_102  # the paper: "350M"


def test_parts_add_up_and_tiny_is_much_smaller():
    counts = parameter_counts(preset("tiny").override(["language.encoder=hash", "language.dim=32"]))
    assert counts["total"] == sum(v for k, v in counts.items() if k != "total")
    assert counts["language encoder (frozen)"] == 0
    assert 0 < counts["total"] < 2e6


def test_the_shipped_recipe_counts_its_vision_goal_head_and_reads_no_weights_file():
    """The reference's recipe (frozen pretrained vision, vision-only goal head) is counted
    whole; `daa model summary --config models/reference/config.json` runs on it."""
    from daa.config import PRETRAINED_VISION

    base = preset("tiny").override(["language.encoder=hash", "language.dim=32", *PRETRAINED_VISION])
    without = parameter_counts(base.override(["policy.vision_goal_weight=0"]))
    counts = parameter_counts(base)
    assert counts["policy.heads"] - without["policy.heads"] == (2 * 64 + 1) * 12  # Linear(2w, 12)
    assert counts["total"] == sum(v for k, v in counts.items() if k != "total")
