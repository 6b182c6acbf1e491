"""Hostile and careless input files, one class each: one line on stderr, exit 2, nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from qreason.cli import main
from qreason.domains import shipped_path

GOLDEN = Path(__file__).parent / "golden"
PLAN = ["--from", "-180/zero", "--to", "0/zero", "--depth", "4"]


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "PANIC" not in err, err
    return err


def test_a_facts_file_that_is_not_utf8_names_the_line(tmp_path, capsys):
    data = (GOLDEN / "fig3.lp").read_bytes()
    cut = data.index(b"\n", 300)
    bad = tmp_path / "bad.lp"
    bad.write_bytes(data[:cut] + b"\nstate(\xff\xfe).\n" + data[cut:])
    assert main(["plan", "--facts", str(bad), *PLAN]) == 2
    line = data[:cut].count(b"\n") + 2
    assert f"bad.lp:{line}: not UTF-8 text (byte 0xff)" in _err(capsys)


@pytest.mark.parametrize("where", ["fact", "rules"])
def test_a_non_ascii_character_clingo_rejects_is_its_lexer_error_not_an_abort(tmp_path, capsys, where):
    """clingo's message for it would hold a cut UTF-8 sequence and abort the process (PANIC)."""
    if where == "fact":
        bad = tmp_path / "bad.lp"
        bad.write_text((GOLDEN / "fig3.lp").read_text(encoding="utf-8") + "\nstate(θ).\n", encoding="utf-8")
        argv = ["plan", "--facts", str(bad), *PLAN]
    else:
        import shutil

        from qreason.rules import shipped_rules_dir

        rules = tmp_path / "rules"
        shutil.copytree(shipped_rules_dir(), rules)
        (rules / "mine.lp").write_text("% θ in a comment is fine\nok(\"θ in a string is fine\").\np(θ).\n",
                                       encoding="utf-8")
        argv = ["plan", "--facts", str(GOLDEN / "fig3.lp"), "--rules", str(rules), *PLAN]
    assert main(argv) == 2
    assert "lexer error, unexpected non-ASCII character" in _err(capsys)


def test_non_ascii_in_comments_and_strings_is_loaded(tmp_path, capsys):
    text = (GOLDEN / "fig3.lp").read_text(encoding="utf-8")
    ok = tmp_path / "ok.lp"
    ok.write_text("% Winkel θ, Kraft F\nnote(\"θ\").\n" + text, encoding="utf-8")
    assert main(["plan", "--facts", str(ok), *PLAN]) == 0
    assert main(["plan", "--facts", str(GOLDEN / "fig3.lp"), *PLAN]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") % 2 == 0 and out[: len(out) // 2] == out[len(out) // 2:]  # the same plans


@pytest.mark.parametrize(("text", "message"), [
    ("theta,theta_dot,theta_ddot,F\n", "has a header (theta, theta_dot, theta_ddot, F) but no rows"),
    ("theta,,theta_ddot,F\n1,2,3,4\n", "column 2 of the header has no name"),
    ("theta,theta_dot,theta_ddot,F\n1,2,3," + "9" * 140_000 + "\n", "line 2: field larger than field limit"),
    (b"theta,F\n\xff\n", "is not a UTF-8 text CSV file"),
])
def test_a_bad_sample_csv_is_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "s.csv"
    (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    assert main(["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta", "--out", str(tmp_path / "o")]
                ) == 2
    assert message in _err(capsys)
    assert not (tmp_path / "o").exists()


def test_a_byte_order_mark_is_no_part_of_a_csv_column_name(tmp_path, capsys):
    import numpy as np

    rng = np.random.default_rng(0)
    f = rng.uniform(-1, 1, 400)
    theta = rng.uniform(-1, 1, 400)
    rows = "\n".join(f"{a:.6f},{b:.6f},{2 * b:.6f}" for a, b in zip(theta, f, strict=True))
    path = tmp_path / "s.csv"
    path.write_text("\ufeffF,theta,theta_ddot\n" + rows + "\n", encoding="utf-8")
    assert main(["induce", str(path), "--x", "F", "--y", "theta_ddot", "--c", "theta", "--out", str(tmp_path / "o")]
                ) == 0
    assert "Q+" in capsys.readouterr().out


def test_a_description_with_a_byte_order_mark_or_not_utf8(tmp_path, capsys):
    text = shipped_path("cartpole").read_bytes().replace(
        b'file = "cartpole-reference.json"',
        f'file = "{shipped_path("cartpole").with_name("cartpole-reference.json")}"'.encode())
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + text)
    assert main(["domains", "--check", str(bom)]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_bytes(text.replace(b"# 50 Hz", b"# 50 Hz \xff"))
    assert main(["domains", "--check", str(bad)]) == 2
    assert "bad.toml:6: not UTF-8 text (byte 0xff)" in _err(capsys)


@pytest.mark.parametrize("argv", [["train", "--depth", "x"], ["bogus"], ["plan"], ["explain"]])
def test_a_usage_error_is_one_line_naming_help(capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = _err(capsys)
    assert "error:" in err and "--help)" in err
