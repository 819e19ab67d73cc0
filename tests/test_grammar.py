"""Grammar files: loading, validation (every problem, with its rule and field), augmentation."""

from __future__ import annotations

import textwrap

import pytest

from flatpack.grammar import (
    GRAMMAR_DIR,
    GrammarError,
    augment,
    builtin_grammars,
    check_files,
    describe_rule,
    load_grammar,
)

GOOD = textwrap.dedent('''
    [grammar]
    name = "mini"
    furniture_type = "cabinet"
    start = "S"
    nonterminals = ["S", "B"]
    terminals = ["hb", "v", "leg"]

    [supertypes]
    h = ["hb"]

    [tokens]
    h = ["h"]
    v = ["v"]
    leg = ["leg"]

    [joints]
    defaults = ["bottom>side"]
    none = ["leg-side"]

    [[rules]]
    id = "1"
    lhs = "S"
    rhs = { b = "hb", l = "v", r = "v", base = "B" }
    contacts = ["b-l", "b-r"]
    relations = ["left_of(l, r)", "spans(b, l, r, x)", "below(base, b)"]
    labels = { b = "bottom", l = "side", r = "side" }

    [[rules]]
    id = "2"
    lhs = "B"
    rhs = { a = "leg", b = "leg" }
    relations = ["mirror(a, b, x)", "has_neighbour(a, h|v, above)"]
    optional = ["a", "b"]
    mirror = [["a", "b", "x"], ["b", "a", "x"]]

    [[rules]]
    id = "3"
    lhs = "B"
    rhs = {}
    ''')


def _write(tmp_path, text, name="g.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_a_good_grammar_loads(tmp_path):
    g = load_grammar(_write(tmp_path, GOOD))
    assert g.name == "mini" and g.start == "S"
    assert g.super_of("hb") == "h" and g.kinds_for("hb") == ("h",)
    assert g.joint_defaults == (("bottom", "side"),)
    assert frozenset(("leg", "side")) in g.joint_none


def test_a_grammar_is_read_once_until_its_file_changes(tmp_path):
    # every parse asks for the grammars: the same bytes give the same grammar (and its
    # augmented rules) without reading the TOML again; an edited file is read afresh
    path = _write(tmp_path, GOOD)
    g = load_grammar(path)
    assert load_grammar(path) is g and augment(g) is augment(load_grammar(path))
    _write(tmp_path, GOOD.replace('name = "mini"', 'name = "mini2"'))
    assert load_grammar(path).name == "mini2"
    _write(tmp_path, "not [toml")
    with pytest.raises(GrammarError):
        load_grammar(path)


def test_every_problem_is_reported_with_its_rule_and_field(tmp_path):
    bad = GOOD.replace('contacts = ["b-l", "b-r"]', 'contacts = ["b-l", "b-x", "bl"]')
    bad = bad.replace('"left_of(l, r)"', '"left_of(l)", "wobbly(l, r)", "spans(b, l, r, q)"')
    bad = bad.replace('lhs = "B"\nrhs = { a', 'lhs = "Q"\nrhs = { a')
    bad = bad.replace('mirror = [["a", "b", "x"], ["b", "a", "x"]]', 'mirror = [["a", "b", "x"], [["b"], "a", "x"]]')
    bad = bad.replace('[joints]', '[joints]\nextra = 1')
    bad = bad.replace('h = ["h"]', 'h = ["h", "plank"]')
    bad = bad.replace('"has_neighbour(a, h|v, above)"', '"has_neighbour(a, h|w, above)"')
    with pytest.raises(GrammarError) as info:
        load_grammar(_write(tmp_path, bad))
    problems = info.value.problems
    text = "\n".join(problems)
    expected = [
        "rule 1.contacts: node 'x' is not defined in rhs",
        "rule 1.contacts: 'bl' is not 'a-b'",
        "rule 1.relations: 'left_of(l)' takes 2 node(s)",
        "rule 1.relations: unknown relation 'wobbly'",
        "rule 1.relations: 'spans(b, l, r, q)': 'q' is not a valid axis",
        "rule 2.lhs: 'Q' is not a nonterminal",
        "rule 2.mirror[1]: use [missing, source, axis]",
        "[joints].extra: unknown field",
        "[tokens].h: unknown primitive kind 'plank'",
        # a symbol of no kind the grammar knows: the relation could never be true
        "rule 2.relations: 'has_neighbour(a, h|w, above)': 'h|w' is not a valid symbol",
    ]
    for e in expected:
        assert e in text, f"missing {e!r} in:\n{text}"
    # each problem is its own line, and they were all collected before raising
    assert len(problems) >= len(expected)


def test_structural_problems_are_reported(tmp_path):
    bad = GOOD.replace('start = "S"', 'start = ["S"]').replace('nonterminals = ["S", "B"]',
                                                              'nonterminals = ["S", "B", "Z"]')
    with pytest.raises(GrammarError) as info:
        load_grammar(_write(tmp_path, bad))
    text = "\n".join(info.value.problems)
    assert "[grammar].start: must be the name of a nonterminal" in text
    assert "nonterminal 'Z': no rule produces it" in text


def test_not_toml_is_one_clear_problem(tmp_path):
    with pytest.raises(GrammarError) as info:
        load_grammar(_write(tmp_path, "[grammar\nname = 1"))
    assert info.value.problems[0].startswith("not valid TOML")


@pytest.mark.parametrize("path", builtin_grammars(), ids=lambda p: p.name)
def test_builtin_grammars_load(path):
    g = load_grammar(path)
    rules = augment(g)
    assert rules and all(not r.is_empty for r in rules)
    # every rule names its furniture family in a comment
    for r in g.rules:
        if r.rhs:
            assert r.comment, f"{path.name}: rule {r.id} has no comment"


def test_check_grammar_command(capsys):
    assert check_files([str(p) for p in builtin_grammars()]) == 0
    out = capsys.readouterr().out
    assert "cabinet-3d" in out and "table-3d" in out


def test_augmented_2d_rules_print():
    g = load_grammar(GRAMMAR_DIR / "cabinet-2d.toml")
    lines = [describe_rule(r) for r in augment(g)]
    print("\n".join(lines))
    # subtypes become their supertype; empty rules are folded into the others
    assert "1~base~x: S -> h(b), h(t), v(l), v(r)   [with 7, 5 empty]" in lines
    assert "2~up~down: X -> h(s)   [with 6, 6 empty]" in lines
    assert any(line.startswith("8: B -> wheel(w1), wheel(w2)") for line in lines)
    assert not any(": X -> X" in line or ": Y -> Y" in line for line in lines), "a cycle"
    assert all(" -> ε" not in line for line in lines)
    # leaves are tried first: a rule whose right side has no nonterminal before the start rule
    ids = [r.id for r in augment(g)]
    assert ids.index("8") < ids.index("1")


def test_folding_keeps_the_meaning_of_relations():
    g = load_grammar(GRAMMAR_DIR / "cabinet-3d.toml")
    by_id = {r.id: r for r in augment(g)}
    # an empty compartment above a shelf: nothing of its kind is next to it on that side
    rels = [x.text() for x in by_id["c3~up"].relations]
    assert "nearest_not(s, X, above)" in rels and "nearest(s, down, below)" in rels
    g = load_grammar(GRAMMAR_DIR / "table-3d.toml")
    by_id = {r.id: r for r in augment(g)}
    # a relation through a removed go-between becomes a direct contact
    for r in augment(g):
        for x in r.relations:
            if x.name == "reaches":
                assert all(n in dict(r.rhs) for n in x.nodes)
