from daa.config import preset
from daa.models.summary import paper_comparable, parameter_counts


def test_paper_preset_has_about_350m_parameters_with_its_language_encoder():
    counts = parameter_counts(preset("paper"))
    n = paper_comparable(counts)
    assert abs(n - 350e6) / 350e6 < 0.10, n
    assert counts["policy.encoder"] > 80e6 and counts["policy.decoder"] > 100e6  # 12 + 12 layers
    assert 100e6 < counts["language encoder (frozen)"] < 130e6  # DeCLUTR-base = RoBERTa-base


def test_parts_add_up_and_tiny_is_much_smaller():
    counts = parameter_counts(preset("tiny").override(["language.encoder=hash", "language.dim=32"]))
    assert counts["total"] == sum(v for k, v in counts.items() if k != "total")
    assert counts["language encoder (frozen)"] == 0
    assert 0 < counts["total"] < 2e6
