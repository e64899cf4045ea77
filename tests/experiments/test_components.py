"""Tests of orienttrack.experiments.components: the paper's methods and the lookup errors."""

import pytest

from orienttrack.experiments import components as C


def test_paper_methods_match_the_paper_columns():
    assert [m.label for m in C.PAPER_METHODS] == [
        "Uniform", "Conf", "Reg", "Comp", "Cosine", "Cosine T*", "Fixed", "Mix", "Dropout", "Reg Iso", "Reg Full"]
    assert [m.key for m in C.PAPER_METHODS if m.ours] == ["comparison", "bingham_regression"]
    # the one addition is marked and labelled so; the paper's cosine row is the raw cosine
    assert [m.key for m in C.PAPER_METHODS if m.addition] == ["cosine_tempered"]
    assert C.get_method("cosine").path.endswith(":CosineSimilarityHistogram")
    assert len(set(C.method_names())) == 11
    assert C.get_method("comparison").needs_grid_features


def test_every_method_and_filter_is_importable():
    for m in C.PAPER_METHODS:
        cls = m.load()
        assert callable(getattr(cls, "fit")) and callable(getattr(cls, "predict"))
    for f in C.FILTERS:
        assert callable(getattr(f.load(), "run"))


def test_missing_components_raise_naming_them():
    with pytest.raises(C.MissingComponentError, match=r"the demo needs orienttrack\.nothing_here:X.*cannot be imported"):
        C.require("orienttrack.nothing_here:X", "the demo")
    with pytest.raises(C.MissingComponentError, match="has no attribute 'NoSuchFilter'"):
        C.require("orienttrack.filters.base:NoSuchFilter", "tracking")
    assert C.require("orienttrack.quaternion", "algebra").__name__ == "orienttrack.quaternion"
    with pytest.raises(ValueError, match="unknown method 'best'; known: uniform"):
        C.get_method("best")
