"""Where the data lives: ``gesturegen.defaults.data_dir`` reads ``GESTUREGEN_DATA``, and
without it names ``shared/data`` in the folder that holds the checkout."""

from __future__ import annotations

from pathlib import Path

import pytest

from gesturegen import defaults
from gesturegen.defaults import DATA_ENV, data_dir


def test_the_data_folder_is_the_setting_when_it_is_set(monkeypatch, tmp_path):
    monkeypatch.setenv(DATA_ENV, str(tmp_path / "takes"))
    assert data_dir() == tmp_path / "takes"


def test_the_setting_expands_the_home_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv(DATA_ENV, str(Path("~", "takes")))
    assert data_dir() == tmp_path / "takes"


@pytest.mark.parametrize("unset", [True, False])
def test_without_the_setting_the_data_is_beside_the_checkout(monkeypatch, unset):
    if unset:
        monkeypatch.delenv(DATA_ENV, raising=False)
    else:
        monkeypatch.setenv(DATA_ENV, "")                  # empty counts as unset
    checkout = Path(defaults.__file__).resolve().parents[2]   # src/gesturegen/defaults.py
    fallback = data_dir()
    assert fallback.parts[-2:] == ("shared", "data")
    assert fallback.parent.parent / checkout.name == checkout
