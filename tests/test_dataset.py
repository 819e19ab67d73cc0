"""Over every shared model (converted once per run by the session fixture): whatever parses
becomes a buildable kit; whatever does not fails cleanly."""

from __future__ import annotations

import pytest

from flatpack.errors import FlatpackError
from flatpack.verify import check


@pytest.mark.dataset
def test_every_kit_of_the_dataset_is_buildable(dataset_kits):
    made, unbuildable, problems = 0, 0, []
    for name, (_, _, kit, err) in sorted(dataset_kits.items()):
        if kit is None:
            assert isinstance(err, FlatpackError) and err.exit_code in (4, 5), (name, err)
            unbuildable += err.exit_code == 5
            continue
        made += 1
        r = check(kit)
        if not r["ok"]:
            problems.append((name, {k: r[k] for k in ("interpenetrating_pairs", "loose_connectors",
                                                      "islands", "holes_outside", "blind_too_deep",
                                                      "not_coaxial") if r[k]}))
    assert made > 0
    assert problems == []
    # parsed models whose parts would not go together (exit 5) stay the exception:
    # 8 of 38 when this was written
    assert unbuildable <= 0.3 * (made + unbuildable), (made, unbuildable)


@pytest.mark.dataset
def test_failures_say_which_primitives_were_left(dataset_kits):
    for name, (_, analysis, kit, err) in dataset_kits.items():
        if kit is None and err.exit_code == 4:
            assert err.message.startswith("no derivation"), (name, err.message)
            assert analysis is not None and analysis.parse is not None
            p = analysis.parse
            # either the primitives no rule could take, by number, or the search limit
            if "limit" in p.reason:
                assert "search limit reached" in err.message, (name, err.message)
                if p.unmatched:  # and what the search came nearest to
                    assert f"at best {len(p.unmatched)} primitive(s) left unmatched" in \
                        err.message, (name, err.message)
            else:
                if p.unmatched:
                    assert f"{len(p.unmatched)} primitive(s) left unmatched" in err.message, \
                        (name, err.message)
                else:  # everything taken, but into groups no rule puts together
                    assert "no rule combines the" in err.message and "(P" in err.message, \
                        (name, err.message)
