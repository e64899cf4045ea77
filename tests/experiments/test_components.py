"""Tests of orienttrack.experiments.components: the paper's methods and the filters."""

import pytest

from orienttrack.experiments import components as C


def test_paper_methods_match_the_paper_columns():
    assert [m.label for m in C.PAPER_METHODS] == [
        "Uniform", "Conf", "Reg", "Comp", "Cosine", "Cosine T*", "Fixed", "Mix", "Dropout", "Reg Iso", "Reg Full"]
    assert [m.key for m in C.PAPER_METHODS if m.ours] == ["comparison", "bingham_regression"]
    # the one addition is marked and labelled so; the paper's cosine row is the raw cosine
    assert [m.key for m in C.PAPER_METHODS if m.addition] == ["cosine_tempered"]
    assert C.get_method("cosine").load().__name__ == "CosineSimilarityHistogram"
    assert len(set(C.method_names())) == 11
    assert C.get_method("comparison").needs_grid_features


def test_every_method_and_filter_is_a_public_class():
    from orienttrack import filters, learn

    for m in C.PAPER_METHODS:
        cls = m.load()
        assert m.estimator in learn.__all__ and cls is getattr(learn, m.estimator)
        assert callable(getattr(cls, "fit")) and callable(getattr(cls, "predict"))
    for f in C.FILTERS:
        assert f.cls is getattr(filters, f.cls.__name__) and callable(getattr(f.cls, "run"))


def test_unknown_method_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown method 'best'; known: uniform"):
        C.get_method("best")
