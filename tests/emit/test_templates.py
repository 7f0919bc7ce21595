"""--templates DIR: a user's template replaces the bundled one of its name, the rest stay bundled."""
from __future__ import annotations

import pytest

from quadgen import cli
from quadgen.codegen.emit.render import bundled_dir


def _build(tmp_path, name, *extra):
    out = tmp_path / name
    assert cli.main(["build", "--law", "smc", "--no-compile", "--out", str(out), *extra]) == 0
    return out / "qg_smc_float"


@pytest.mark.slow
def test_a_user_template_replaces_the_bundled_one(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    text = (bundled_dir() / "qg_params.h.j2").read_text()
    (mine / "qg_params.h.j2").write_text("/* my airframe's notes */\n" + text)
    plain, custom = _build(tmp_path, "plain"), _build(tmp_path, "custom", "--templates", str(mine))
    assert (custom / "qg_params.h").read_text() == "/* my airframe's notes */\n" + (plain / "qg_params.h").read_text()
    for path in plain.iterdir():
        if path.is_file() and path.name != "qg_params.h":
            assert (custom / path.name).read_bytes() == path.read_bytes(), path.name
    capsys.readouterr()


def test_bad_templates_are_one_line(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "qg_parms.h.j2").write_text("typo\n")
    out = tmp_path / "out"
    assert cli.main(["build", "--law", "smc", "--no-compile", "--out", str(out), "--templates", str(mine)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "qg_parms.h.j2 is not a quadgen template" in err[0]
    (mine / "qg_parms.h.j2").unlink()
    (mine / "qg_params.h.j2").write_text("{{ no_such_variable }}\n")
    assert cli.main(["build", "--law", "smc", "--no-compile", "--out", str(out), "--templates", str(mine)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"template {mine / 'qg_params.h.j2'}" in err[0] and "no_such_variable" in err[0]
    assert cli.main(["build", "--law", "smc", "--no-compile", "--out", str(out), "--templates", str(tmp_path / "none")]) == 2
    assert "no such folder" in capsys.readouterr().err


def _config_with_templates(tmp_path, value: str):
    """The bundled config with [emit] templates = value, written beside the test's folders."""
    from quadgen.codegen.model.params import default_config_path
    text = default_config_path().read_text()
    assert text.count('templates = ""') == 1
    path = tmp_path / "my.toml"
    path.write_text(text.replace('templates = ""', f"templates = {value}"))
    return path


@pytest.mark.slow
def test_the_configs_templates_folder_is_relative_to_it_and_yields_to_the_option(tmp_path, capsys, monkeypatch):
    mine, other = tmp_path / "mine", tmp_path / "other"
    for folder, note in ((mine, "mine"), (other, "other")):
        folder.mkdir()
        (folder / "qg_params.h.j2").write_text(f"/* {note} */\n" + (bundled_dir() / "qg_params.h.j2").read_text())
    config = _config_with_templates(tmp_path, '"mine"')
    monkeypatch.chdir(other)  # a relative folder is the config file's, not the working directory's
    by_config = _build(tmp_path, "config", "--params", str(config))
    assert (by_config / "qg_params.h").read_text().startswith("/* mine */\n")
    by_option = _build(tmp_path, "option", "--params", str(config), "--templates", str(other))
    assert (by_option / "qg_params.h").read_text().startswith("/* other */\n")
    capsys.readouterr()


@pytest.mark.parametrize("value, words", [
    ('"none"', "no such folder"),
    ('"mine"', "qg_parms.h.j2 is not a quadgen template"),
    ("3", "expected a folder name in quotes"),
])
def test_a_bad_templates_key_is_one_line_and_writes_nothing(tmp_path, capsys, value, words):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "qg_parms.h.j2").write_text("typo\n")
    config = _config_with_templates(tmp_path, value)
    out = tmp_path / "out"
    assert cli.main(["build", "--law", "smc", "--no-compile", "--out", str(out), "--params", str(config)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "my.toml: [emit] templates" in err[0] and words in err[0], err
    assert not out.exists()
