"""Model files below the persistence layer: the checksum, the bounded reading of a document and
of a file, the typed look-ups, the limits on programs, and the atomic write."""

import hashlib
import json
import os
import re

import pytest

from skgp_ehsi import ModelFileError
from skgp_ehsi._common import model_file as _model_file
from skgp_ehsi._common.model_file import (
    FORMAT_NAME,
    FORMAT_VERSION,
    MAX_NESTING,
    all_str,
    bounded_program,
    checksum,
    feature_names_in,
    finite,
    read_bounded,
    read_document,
    require,
    write_atomically,
)

PAYLOAD = {"settings": {"max_depth": 6}, "model": {"expression": "x0 + 1.5", "constants": [1.5]}}


def document(payload=PAYLOAD, **fields):
    """The text of a signed model file holding ``payload``, with ``fields`` overridden."""
    content = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "payload": payload,
               "sha256": checksum(payload)}
    return json.dumps(content | fields)


# -- the checksum ---------------------------------------------------------------------------------


def test_the_checksum_is_the_sha256_of_sorted_compact_json():
    expected = hashlib.sha256('{"a":1,"b":[1.5,"é"]}'.encode()).hexdigest()
    assert checksum({"b": [1.5, "é"], "a": 1}) == expected


def test_the_checksum_ignores_key_order_and_sees_any_change_of_content():
    assert checksum({"a": 1, "b": {"c": 2, "d": 3}}) == checksum({"b": {"d": 3, "c": 2}, "a": 1})
    assert checksum({"a": 1.0}) != checksum({"a": 1.0000000000000002})
    assert checksum({"a": [1, 2]}) != checksum({"a": [2, 1]})


def test_a_payload_with_nan_has_no_checksum():
    with pytest.raises(ValueError):
        checksum({"a": float("nan")})


# -- read_document --------------------------------------------------------------------------------


def test_a_signed_document_gives_back_its_payload():
    assert read_document(document()) == PAYLOAD


def test_a_document_that_is_not_text_is_a_type_error():
    with pytest.raises(TypeError, match="Model text must be a str, got bytes"):
        read_document(document().encode())


def test_a_document_beyond_the_size_bound_is_refused(monkeypatch):
    text = document()
    monkeypatch.setattr(_model_file, "MAX_FILE_BYTES", len(text) - 1)
    with pytest.raises(ModelFileError, match=f"has {len(text)} characters, more than"):
        read_document(text)


def test_nesting_up_to_the_bound_is_read_and_one_level_more_is_refused():
    # The document is one level and the payload a second: the rest is nested lists.
    def nested(levels):
        return {"deep": json.loads("[" * levels + "]" * levels)}

    assert read_document(document(nested(MAX_NESTING - 2))) == nested(MAX_NESTING - 2)
    with pytest.raises(ModelFileError, match=f"nests deeper than {MAX_NESTING} levels"):
        read_document(document(nested(MAX_NESTING - 1)))


def test_brackets_inside_strings_do_not_count_as_nesting():
    payload = {"text": '[[[[[[[[[[[[[[[[[[[[ \\" {{{{{{{{{{{{{{{{{{{{'}
    assert read_document(document(payload)) == payload


def test_a_json_value_that_is_not_an_object_is_not_a_model_file():
    with pytest.raises(ModelFileError, match=re.escape(f"no format {FORMAT_NAME!r}")):
        read_document("[1, 2, 3]")


@pytest.mark.parametrize(("fields", "key"), [
    ({"format_version": True}, "format_version"),  # a bool is no version number
    ({"format_version": "1"}, "format_version"),
    ({"sha256": 12}, "sha256"),
])
def test_fields_of_the_wrong_type_are_named(fields, key):
    with pytest.raises(ModelFileError, match=f"'{key}' in the model file has the wrong type"):
        read_document(document(**fields))


def test_a_checksum_mismatch_quotes_both_checksums():
    actual = checksum(PAYLOAD)
    text = document(sha256="0" * 64)
    message = f"(sha256 {actual[:12]}..., file says 000000000000...)"
    with pytest.raises(ModelFileError, match=re.escape(message)):
        read_document(text)


# -- typed look-ups -------------------------------------------------------------------------------


def test_require_returns_a_value_of_the_asked_type():
    assert require({"n": 3}, "n", int, "model ") == 3
    assert require({"flag": True}, "flag", bool, "") is True


@pytest.mark.parametrize(("mapping", "message"), [
    ({}, "The model file lacks model 'n'."),
    ([1, 2], "The model file lacks model 'n'."),  # not a mapping at all
    ({"n": "3"}, "model 'n' in the model file has the wrong type."),
    ({"n": True}, "model 'n' in the model file has the wrong type."),  # bool is an int subclass
])
def test_require_names_what_is_missing_or_mistyped(mapping, message):
    with pytest.raises(ModelFileError, match=re.escape(message)):
        require(mapping, "n", int, "model ")


def test_all_str_wants_a_list_of_strings():
    assert all_str([]) and all_str(["a", "b"])
    assert not all_str(["a", 1])
    assert not all_str(("a", "b"))  # JSON arrays come back as lists, never tuples
    assert not all_str("ab")


def test_finite_passes_numbers_and_names_the_value_that_is_not():
    assert finite(-2.5, "intercept") == -2.5
    for value in (float("inf"), float("-inf"), float("nan")):
        with pytest.raises(ModelFileError, match="The model file's slope is not finite"):
            finite(value, "slope")


def test_feature_names_must_be_text_and_one_per_feature():
    assert feature_names_in({}, 2) is None
    names = feature_names_in({"feature_names_in": ["a", "b"]}, 2)
    assert names.dtype == object and list(names) == ["a", "b"]
    for bad in (["a"], ["a", 2]):
        with pytest.raises(ModelFileError, match="feature names do not match n_features_in"):
            feature_names_in({"feature_names_in": bad}, 2)


# -- bounded_program ------------------------------------------------------------------------------


def chain(n_terms):
    """``x0 + x0 + ...``: 2 * n_terms - 1 nodes."""
    return " + ".join(["x0"] * n_terms)


def test_a_program_within_its_limits_is_parsed_with_its_names():
    program = bounded_program("a + tanh(b)", ["a", "b"], ["add", "tanh"], {"max_depth": 6})
    assert program.size == 4 and program.features_used() == {0, 1}


def test_the_scaling_may_add_four_nodes_beyond_max_size_but_no_more():
    settings = {"max_size": 3, "max_depth": 20}
    assert bounded_program(chain(4), ["x0"], ["add"], settings).size == 7
    with pytest.raises(ModelFileError, match=r"9 nodes, more than its max_size \(3\)"):
        bounded_program(chain(5), ["x0"], ["add"], settings)


def test_the_scaling_may_add_two_levels_beyond_max_depth_but_no_more():
    settings = {"max_depth": 2}
    assert bounded_program("tanh(tanh(tanh(x0)))", ["x0"], ["tanh"], settings).depth == 4
    with pytest.raises(ModelFileError, match=r"5 levels deep, beyond its max_depth \(2\)"):
        bounded_program("tanh(tanh(tanh(tanh(x0))))", ["x0"], ["tanh"], settings)


def test_the_file_limit_holds_whatever_max_size_says(monkeypatch):
    monkeypatch.setattr(_model_file, "MAX_PROGRAM_NODES", 5)
    for max_size in (None, 1000):
        settings = {"max_size": max_size, "max_depth": 20}
        assert bounded_program(chain(5), ["x0"], ["add"], settings).size == 9
        with pytest.raises(ModelFileError, match="the file limit \\(5\\) allow"):
            bounded_program(chain(6), ["x0"], ["add"], settings)


@pytest.mark.parametrize(("text", "names", "functions"), [
    (1.5, ["x0"], ["add"]),
    ("x0", "x0", ["add"]),
    ("x0", ["x0"], [1]),
])
def test_an_expression_names_or_functions_that_are_not_text_are_refused(text, names, functions):
    with pytest.raises(ModelFileError, match="expression, names or function set are not text"):
        bounded_program(text, names, functions, {"max_depth": 6})


@pytest.mark.parametrize(("text", "functions", "cause"), [
    ("y + 1", ["add"], "Unknown feature 'y'"),
    ("x0 +", ["add"], ""),
    ("x0", ["no_such_function"], "Unknown function 'no_such_function'"),
])
def test_an_expression_that_cannot_be_read_says_why(text, functions, cause):
    with pytest.raises(ModelFileError, match="expression cannot be read: " + re.escape(cause)):
        bounded_program(text, ["x0"], functions, {"max_depth": 6})


# -- write_atomically -----------------------------------------------------------------------------


def test_a_write_holds_the_text_as_utf8_and_replaces_the_old_content(tmp_path):
    path = tmp_path / "model.json"
    path.write_text("old content that is longer than the new one")
    write_atomically(str(path), '{"name": "position [°]"}')
    assert path.read_bytes() == '{"name": "position [°]"}'.encode()
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]


def test_a_new_file_gets_the_permissions_open_would_give(tmp_path):
    previous = os.umask(0o027)
    try:
        write_atomically(str(tmp_path / "model.json"), "{}")
    finally:
        os.umask(previous)
    assert oct(os.stat(tmp_path / "model.json").st_mode & 0o777) == oct(0o640)


def test_a_failed_write_leaves_the_target_and_no_temporary_file(tmp_path):
    path = tmp_path / "model.json"
    path.write_text("keep me")
    with pytest.raises(TypeError):
        write_atomically(str(path), b"bytes are not text")
    assert path.read_text() == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]


# -- read_bounded ---------------------------------------------------------------------------------


def test_a_file_of_exactly_the_bound_is_read_and_one_byte_more_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(_model_file, "MAX_FILE_BYTES", 12)
    path = tmp_path / "model.json"
    path.write_bytes('{"a": "é"} '.encode())  # 12 bytes, 11 characters: the bound is in bytes
    assert read_bounded(path) == '{"a": "é"} '
    path.write_bytes('{"a": "é"}  '.encode())
    with pytest.raises(ModelFileError, match="13 bytes, more than a model file holds"):
        read_bounded(path)


def test_a_missing_file_is_named_with_the_reason(tmp_path):
    path = tmp_path / "absent.json"
    with pytest.raises(ModelFileError, match=re.escape(f"{path}: cannot read the model file (No")):
        read_bounded(str(path))


def test_text_that_is_not_utf8_is_refused_at_its_first_bad_byte(tmp_path):
    path = tmp_path / "model.json"
    path.write_bytes(b'{"a\xff": 1}')
    with pytest.raises(ModelFileError, match=re.escape("(invalid start byte at byte 3)")):
        read_bounded(path)


def test_a_pipe_is_refused_without_being_opened(tmp_path):
    # Opening a FIFO for reading would block until a writer comes: the stat must refuse it.
    path = tmp_path / "pipe.json"
    os.mkfifo(path)
    with pytest.raises(ModelFileError, match=re.escape(f"{path}: not a regular file.")):
        read_bounded(path)
