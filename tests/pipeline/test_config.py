"""RunConfig: coercion, TOML loading, flag precedence and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.errors import ConfigError
from vheval.pipeline.config import RunConfig


def test_defaults_are_the_embedded_demo_job() -> None:
    cfg = RunConfig()
    assert (cfg.benchmark, cfg.sum, cfg.apm, cfg.mode, cfg.envs) == (
        "demo", "blip=bundled:sum-blip", "bart=bundled:apm-bart-reinforce", "open", None)
    assert (cfg.objective, cfg.regime) == (None, None)  # labels come from the APM's card
    assert cfg.run_dir().parent == Path("runs")


def test_flag_strings_are_coerced() -> None:
    cfg = RunConfig.from_mapping({"envs": "1, 3,env5", "seeds": "0,1,2", "batch-size": "4",
                                  "no_cache": True, "metrics": "bleu,CIDEr"})
    assert cfg.envs == ("env1", "env3", "env5")
    assert cfg.seeds == (0, 1, 2)
    assert cfg.batch_size == 4
    assert cfg.cache is False
    assert cfg.metrics == ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "CIDEr")
    assert RunConfig.from_mapping({"envs": "all"}).envs is None


@pytest.mark.parametrize(
    ("raw", "needle"),
    [
        ({"mode": "half-open"}, "mode must be one of open, closed"),
        ({"split": "train"}, "split must be one of"),
        ({"batch_size": 0}, "batch_size must be a positive integer"),
        ({"seeds": "0,0"}, "seeds must be distinct"),
        ({"seeds": "a"}, "integer seeds"),
        ({"view": "top"}, "view must be one of"),
        ({"sum": ""}, "--sum must be a model name"),
        ({"metrics": "BLEURT"}, "unknown metric"),
        ({"limit": True}, "positive integer"),
    ],
)
def test_bad_values_raise_one_clear_config_error(raw: dict[str, object], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        RunConfig.from_mapping(raw)


def test_toml_values_with_flags_overriding(tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text('sum = "oracle"\napm = "gold"\nseeds = [3, 4]\nmode = "closed"\n'
                    'observations = "obs/manifest.jsonl"\nbatch-size = 2\n')
    cfg = RunConfig.from_toml(toml, apm="retrieval", mode=None, limit=5)
    assert cfg.apm == "retrieval"  # flag wins
    assert cfg.mode == "closed"  # None = flag not given
    assert cfg.seeds == (3, 4) and cfg.batch_size == 2 and cfg.limit == 5
    assert cfg.observations == tmp_path / "obs" / "manifest.jsonl"  # relative to the file


def test_toml_run_table_is_accepted(tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text('[run]\napm = "gold"\n')
    assert RunConfig.from_toml(toml).apm == "gold"


def test_unknown_toml_key_names_key_and_file(tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text('apm = "gold"\nnum_beam = 3\n')
    with pytest.raises(ConfigError) as info:
        RunConfig.from_toml(toml)
    assert "num_beam" in str(info.value) and str(toml) in str(info.value)


def test_broken_or_missing_toml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        RunConfig.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("apm = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        RunConfig.from_toml(bad)


def test_identity_ignores_output_and_cache_but_not_models() -> None:
    base = RunConfig()
    assert base.config_hash() == RunConfig(output=Path("x"), cache=False, batch_size=3,
                                           threads=2, name="n").config_hash()
    assert base.config_hash() != RunConfig(limit=3).config_hash()  # other episodes
    assert base.config_hash() != RunConfig(apm="gold").config_hash()
    assert base.auto_name() != RunConfig(apm="gold").auto_name()
    assert base.auto_name() == RunConfig().auto_name()  # deterministic: a rerun resumes



def test_trials_of_two_configurations_have_distinct_readable_names() -> None:
    il = RunConfig(apm="bart=ckpt/apm-bart-il/seed-0").auto_name()
    rl = RunConfig(apm="bart=ckpt/apm-bart-reinforce/seed-0").auto_name()
    assert "apm_bart_il_seed_0" in il and "apm_bart_reinforce_seed_0" in rl
    long = RunConfig(apm="t5=/x/" + "a" * 60 + "-end").auto_name()
    assert "t5_aaa" in long and "_end" in long  # both ends of a long name survive

def test_bad_toml_value_names_the_file(tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text('mode = "sideways"\n')
    with pytest.raises(ConfigError) as info:
        RunConfig.from_toml(toml)
    assert str(toml) in str(info.value) and "mode must be one of" in str(info.value)
    toml.write_text('seeds = "zero"\n')
    with pytest.raises(ConfigError, match="setting 'seeds' in"):
        RunConfig.from_toml(toml)
