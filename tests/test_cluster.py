"""Cluster profiles (campaign/scheduling/profile.py): validation messages, where the profile is found, CLI overrides."""
from __future__ import annotations

from pathlib import Path

import pytest

from campaign.scheduling.profile import (ClusterProfile, find_profile, load_profile, parse_profile, resolve_options,
                              time_limit_seconds, user_profile_path)
from campaign.errors import SpecError
from campaign.layout import CampaignLayout

FULL = """\
scheduler = "slurm"
partition = "compute"
account = "proj-granular"
time = "1-02:30:00"
ranks = 4
throttle = 20
cpus_per_node = 48
launcher = "mpirun"
modules = ["openmpi/4.1", "liggghts/3.8"]
sbatch_args = ["--qos=normal", "--mem-per-cpu=2G"]
"""


def test_full_profile_reads_every_key(tmp_path):
    path = tmp_path / "cluster.toml"
    path.write_text(FULL)
    profile = load_profile(path)
    assert profile == ClusterProfile(scheduler="slurm", partition="compute", account="proj-granular",
                                     time="1-02:30:00", ranks=4, throttle=20, cpus_per_node=48,
                                     launcher="mpirun", modules=["openmpi/4.1", "liggghts/3.8"],
                                     sbatch_args=["--qos=normal", "--mem-per-cpu=2G"], source=str(path))


@pytest.mark.parametrize("doc, match", [
    ({"partion": "x"}, r"unknown key 'partion'; did you mean 'partition'\?"),
    ({"cpus": 4}, r"unknown key 'cpus'; did you mean 'cpus_per_node'\?"),
    ({"colour": "blue"}, r"unknown key 'colour'; known keys: account, chunk_size, cpus_per_node"),
    ({"ranks": "4"}, r"ranks = '4' must be a whole number >= 1, not a str"),
    ({"ranks": 2.5}, r"ranks = 2.5 must be a whole number >= 1, not a float"),
    ({"ranks": True}, r"ranks = True must be a whole number"),
    ({"throttle": 0}, r"throttle = 0 is below 1"),
    ({"cpus_per_node": -2}, r"cpus_per_node = -2 is below 1"),
    ({"time": "2h"}, r"time = '2h' is not a time limit; write HH:MM:SS or D-HH:MM:SS"),
    ({"time": "01:75:00"}, r"minutes and seconds must be 00-59"),
    ({"time": "00:00:00"}, r"is zero; give a limit of at least 00:01:00"),
    ({"time": 3600}, r"time = 3600 is not a time limit"),
    ({"partition": "two words"}, r"partition = 'two words' must be one word"),
    ({"partition": 7}, r"partition = 7 must be one word"),
    ({"modules": "openmpi"}, r"modules = 'openmpi' must be a list of strings"),
    ({"modules": ["openmpi liggghts"]}, r"'openmpi liggghts' is not a module name"),
    ({"sbatch_args": ["qos=normal"]}, r"'qos=normal' is not an sbatch option"),
    ({"launcher": "srun"}, r"launcher = 'srun' is not supported; use one of 'mpirun'"),
    ({"scheduler": "pbs"}, r"scheduler = 'pbs' is not a queueing backend; choose one of local, slurm"),
    ({"ranks": 64, "cpus_per_node": 48}, r"ranks = 64 is above cpus_per_node = 48; a run must fit on one node"),
])
def test_bad_profiles_are_refused_with_the_key_value_and_fix(doc, match):
    with pytest.raises(SpecError, match=match):
        parse_profile(doc, source="site.toml")


def test_messages_name_the_file(tmp_path):
    path = tmp_path / "cluster.toml"
    path.write_text('ranks = "many"\n')
    with pytest.raises(SpecError, match=rf"{path}: ranks = 'many'"):
        load_profile(path)
    path.write_text("ranks = \n")
    with pytest.raises(SpecError, match=r"not valid TOML"):
        load_profile(path)
    with pytest.raises(SpecError, match=r"does not exist; write one \(see docs/cluster.md\)"):
        load_profile(tmp_path / "missing.toml")


@pytest.mark.parametrize("text, seconds", [("00:01:00", 60), ("04:00:00", 14400), ("1-00:00:00", 86400),
                                            ("100:00:00", 360000), ("0:00:30", 30)])
def test_time_limits(text, seconds):
    assert time_limit_seconds(text) == seconds


def test_profile_is_found_in_the_campaign_then_the_user_config(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    layout = CampaignLayout(tmp_path / "camp")
    layout.root.mkdir()
    assert find_profile(layout) == ClusterProfile(source="no cluster profile")
    user = user_profile_path()
    assert user == tmp_path / "config" / "campaign" / "cluster.toml"
    user.parent.mkdir(parents=True)
    user.write_text('partition = "user"\n')
    assert find_profile(layout).partition == "user"
    layout.cluster_profile.write_text('partition = "campaign"\n')
    assert find_profile(layout).partition == "campaign"
    explicit = tmp_path / "explicit.toml"
    explicit.write_text('partition = "explicit"\n')
    assert find_profile(layout, explicit).partition == "explicit"


def test_user_config_defaults_to_home(tmp_path, monkeypatch):
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert user_profile_path() == Path(tmp_path) / ".config" / "campaign" / "cluster.toml"


def test_command_line_overrides_the_profile():
    profile = parse_profile({"partition": "compute", "account": "a1", "time": "04:00:00", "ranks": 4,
                             "throttle": 10, "cpus_per_node": 8, "sbatch_args": ["--qos=low"]})
    options = resolve_options(profile)
    assert (options.partition, options.account, options.time_limit, options.ranks, options.throttle) == \
        ("compute", "a1", "04:00:00", 4, 10)
    options = resolve_options(profile, ranks=2, partition="short", time_limit="00:30:00", throttle=3,
                              account="a2", extra_args=["--qos=high"], dry_run=True)
    assert (options.partition, options.account, options.time_limit, options.ranks, options.throttle) == \
        ("short", "a2", "00:30:00", 2, 3)
    assert options.extra_args == ["--qos=low", "--qos=high"]  # sbatch keeps the last one
    assert options.dry_run
    assert resolve_options(ClusterProfile()).ranks == 1


@pytest.mark.parametrize("kwargs, match", [
    ({"ranks": 16}, r"--ranks with site.toml: ranks = 16 is above cpus_per_node = 8; a run must fit on one node: "
                    r"use --ranks 8 or fewer"),
    ({"ranks": 0}, r"--ranks = 0 is below 1"),
    ({"throttle": 0}, r"--throttle = 0 is below 1"),
    ({"time_limit": "90"}, r"--time = '90' is not a time limit"),
    ({"extra_args": ["qos"]}, r"--sbatch-arg: 'qos' is not an sbatch option; .*--sbatch-arg=--qos=normal"),
    ({"partition": "a b"}, r"--partition = 'a b' must be one word"),
])
def test_bad_command_line_values(kwargs, match):
    profile = parse_profile({"cpus_per_node": 8}, source="site.toml")
    with pytest.raises(SpecError, match=match):
        resolve_options(profile, **kwargs)
