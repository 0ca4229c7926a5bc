import pytest
import torch

from daa.config import LanguageConfig
from daa.errors import ConfigError
from daa.models.language import (
    CachedLanguage,
    DeclutrEncoder,
    HashEncoder,
    LanguageEmbedding,
    MiniLMEncoder,
    build_language_encoder,
)


class CountingEncoder:
    def __init__(self):
        self.inner = HashEncoder(8, 6)
        self.dim = 8
        self.seen: list[str] = []

    def encode(self, texts):
        self.seen += texts
        return self.inner.encode(texts)


def test_cache_encodes_each_distinct_string_once():
    enc = CountingEncoder()
    cache = CachedLanguage(enc)
    first = cache.encode(["grasp nut", "place nut", "grasp nut"])
    second = cache.encode(["place nut", "open bottle", "grasp nut"])
    assert sorted(enc.seen) == ["grasp nut", "open bottle", "place nut"]
    assert len(cache) == 3
    assert torch.equal(first.tokens[0], first.tokens[2])
    assert torch.equal(second.tokens[2], first.tokens[0])
    assert torch.equal(second.pooled[0], enc.inner.encode(["place nut"]).pooled[0])


def test_hash_encoder_pads_to_max_tokens_with_a_mask():
    emb = HashEncoder(16, 5).encode(["a b c", "one two three four five six seven"])
    assert emb.tokens.shape == (2, 5, 16) and emb.pooled.shape == (2, 16)
    assert emb.mask.tolist() == [[True, True, True, False, False], [True] * 5]
    assert torch.all(emb.tokens[0, 3:] == 0)
    assert not torch.allclose(emb.pooled[0], emb.pooled[1])


def test_select_gathers_rows():
    emb = HashEncoder(4, 3).encode(["a", "b", "c"])
    sub = emb.select([2, 0])
    assert isinstance(sub, LanguageEmbedding) and len(sub) == 2
    assert torch.equal(sub.tokens[0], emb.tokens[2])


def test_minilm_encodes_offline_from_the_installed_package(monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    enc = build_language_encoder(LanguageConfig(encoder="minilm", dim=384, max_tokens=12))
    emb = enc.encode(["grasp the red nut with the right gripper", "open the bottle"])
    assert emb.tokens.shape == (2, 12, 384) and emb.mask.shape == (2, 12)
    assert emb.mask[:, 0].all() and not emb.mask[1].all()
    assert torch.allclose(emb.pooled.norm(dim=-1), torch.ones(2), atol=1e-4)
    assert (emb.pooled[0] @ emb.pooled[1]).item() < 0.99


def test_missing_model_directories_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="language.path"):
        DeclutrEncoder("")
    with pytest.raises(ConfigError, match="nowhere"):
        DeclutrEncoder(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="nowhere"):
        MiniLMEncoder(path=tmp_path / "nowhere")


@pytest.mark.parametrize("name", ["tiny", "small"])
def test_no_instruction_of_any_task_group_is_truncated_at_the_preset_token_limit(name):
    from transformers import AutoTokenizer

    from daa.config import preset
    from daa.models.language import minilm_path
    from daa.sim.tasks import GROUPS, get_task

    cfg = preset(name).language
    assert cfg.encoder == "minilm"
    tokenizer = AutoTokenizer.from_pretrained(str(minilm_path()))
    for group in GROUPS:
        texts = sorted(get_task(group).instructions())
        lengths = [len(ids) for ids in tokenizer(texts)["input_ids"]]
        longest = max(range(len(texts)), key=lengths.__getitem__)
        assert lengths[longest] <= cfg.max_tokens, f"{group}: {texts[longest]!r} has {lengths[longest]} tokens"


def test_minilm_weights_other_than_the_published_file_are_refused(tmp_path):
    import pytest

    from daa.errors import ConfigError
    from daa.models.language import MINILM_SHA256, check_minilm_weights, minilm_path

    check_minilm_weights(minilm_path() / "model.safetensors")  # the installed package's pass
    forged = tmp_path / "model.safetensors"
    forged.write_bytes(b"not the weights")
    with pytest.raises(ConfigError, match=f"not all-MiniLM-L6-v2's {MINILM_SHA256}"):
        check_minilm_weights(forged)
