"""The error family: known errors are one line and an exit code; anything else is a bug with its traceback."""

import pytest

from robotd import cli
from robotd.config import ConfigError
from robotd.errors import RecordingError, RobotdError, UsageError
from robotd.model.persistence import ModelFileError


def test_the_family_tree():
    assert issubclass(ConfigError, UsageError) and issubclass(UsageError, RobotdError)
    assert issubclass(RecordingError, RobotdError) and issubclass(ModelFileError, RobotdError)
    assert UsageError.exit_code == 2 and RecordingError.exit_code == 2 and ModelFileError.exit_code == 1


def test_a_bad_config_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nrate_hz = -1\n")
    assert cli.main(["config", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "rate_hz" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_bug_is_not_reported_as_a_bad_option(monkeypatch, tmp_path):
    def broken(args):
        raise ValueError("a numpy-style bug deep in a run")

    monkeypatch.setattr(cli, "cmd_config_check", broken)
    with pytest.raises(ValueError, match="numpy-style bug"):
        cli.main(["config", "check", str(tmp_path / "x.toml")])


def test_an_unknown_message_schema_is_a_usage_error(capsys):
    assert cli.main(["messages", "--schema", "robotd.Nope"]) == 2
    assert cli.main(["messages", "--schema", "robotd.State"]) == 0


def test_landmark_mode_config_and_the_old_vision_key():
    from robotd.config import from_dict

    assert from_dict({}).camera.landmarks == "vision"  # the paper's system is the default
    assert from_dict({"camera": {"vision": False}}).camera.landmarks == "abstract"  # robotd 0.1's key still read
    with pytest.raises(ConfigError, match=r"\[camera\] landmarks"):
        from_dict({"robot": {"backend": "koala", "port": "/dev/ttyUSB0"}, "camera": {"landmarks": "abstract"}})
    with pytest.raises(ConfigError, match=r"\[camera\] landmarks"):
        from_dict({"camera": {"landmarks": "sonar"}})
    with pytest.raises(ConfigError, match=r"\[camera\] abstract_miss"):
        from_dict({"camera": {"abstract_miss": 1.5}})


@pytest.mark.parametrize("noise,says", [("miss=lots", "not a number"), ("gain=5", "outside"),
                                        ("blur=1", "unknown key")])
def test_bad_noise_options_are_named(noise, says, capsys):
    assert cli.main(["experiment", "recognition", "--landmarks", "abstract", "--cycles", "10", "--noise", noise]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def test_a_recognition_run_needs_cycles_and_poses(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["experiment", "recognition", "--cycles", "0"])
    assert e.value.code == 2 and "less than 2" in capsys.readouterr().err
