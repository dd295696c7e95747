import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from zerodex.grounding.errors import NoVotesError, VotingError
from zerodex.grounding.voting import Ballot, rank_weight, tally_votes

DEPTHS = np.arange(0.5, 2.0001, 0.05)
CANDS = np.stack([np.zeros_like(DEPTHS), DEPTHS, np.full_like(DEPTHS, 0.3)], axis=1)


def test_most_voted_candidate_wins_and_gives_its_point():
    ballots = [Ballot("a", (10, 11)), Ballot("b", (11, 10)), Ballot("c", (11,)), Ballot("d", (4,))]
    r = tally_votes(ballots, CANDS, top_m=2, depths_m=DEPTHS)
    assert r.winner_index == 11
    assert np.allclose(r.point_world, CANDS[11])
    assert r.depth_m == pytest.approx(DEPTHS[11])
    assert r.decided_by == "votes"
    assert [t.index for t in r.tallies] == [11, 10, 4]
    assert r.tallies[0].views == ("a", "b", "c")


def test_equal_counts_are_broken_by_rank_weight():
    ballots = [Ballot("a", (5, 9)), Ballot("b", (5, 9)), Ballot("c", (9, 5))]
    r = tally_votes(ballots, CANDS, top_m=3, depths_m=DEPTHS)
    assert r.winner_index == 5
    assert r.decided_by == "rank_weight"
    assert r.tallies[0].rank_weight == pytest.approx(1 + 1 + 2 / 3)


def test_equal_weight_is_broken_by_nearness_to_median_depth():
    # 3 and 20 each one first choice; a third view's votes for 14 and 15 pull the median towards 20.
    ballots = [Ballot("a", (3, 14)), Ballot("b", (20, 15)), Ballot("c", (16,))]
    r = tally_votes(ballots, CANDS, top_m=2, depths_m=DEPTHS)
    assert r.median_depth_m == pytest.approx(DEPTHS[15])
    # 3, 20, 16 all have one first-choice vote; 16 is nearest the median.
    assert r.winner_index == 16
    assert r.decided_by == "median_depth"


def test_full_tie_goes_to_the_smaller_index():
    ballots = [Ballot("a", (8,)), Ballot("b", (12,))]
    r = tally_votes(ballots, CANDS, top_m=1, depths_m=DEPTHS)
    assert r.winner_index == 8
    assert r.decided_by == "index"


def test_invalid_votes_are_rejected_with_reasons():
    ballots = [
        Ballot("a", (2, 2, 99, 7, 8), drawn_indices=(2, 7)),
    ]
    r = tally_votes(ballots, CANDS, top_m=2)
    assert [(v.index, v.reason) for v in r.rejected] == [(2, "duplicate"), (99, "out_of_range"), (8, "not_drawn")]
    assert [t.index for t in r.tallies] == [2, 7]
    r1 = tally_votes([Ballot("a", (1, 2, 3, 4))], CANDS, top_m=2)
    assert [(v.index, v.reason) for v in r1.rejected] == [(3, "beyond_top_m"), (4, "beyond_top_m")]


def test_no_valid_votes_is_a_typed_failure_naming_each_view():
    with pytest.raises(NoVotesError, match=r"'a': no candidate named; 'b': 40 out_of_range") as exc:
        tally_votes([Ballot("a", ()), Ballot("b", (40,))], CANDS)
    assert exc.value.reason == "no_votes"
    with pytest.raises(NoVotesError, match="no view cast a ballot"):
        tally_votes([], CANDS)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(candidates_world=np.zeros((0, 3))), "shape"),
        (dict(top_m=0), "top_m"),
        (dict(depths_m=np.zeros(3)), "depths_m"),
    ],
)
def test_malformed_input_is_a_voting_error(kwargs, message):
    args = dict(ballots=[Ballot("a", (1,))], candidates_world=CANDS)
    args.update(kwargs)
    with pytest.raises(VotingError, match=message):
        tally_votes(**args)


def test_ballot_rejects_non_integers_and_duplicate_views():
    with pytest.raises(VotingError, match="view 'a'.*integers"):
        Ballot("a", (1.5,))
    with pytest.raises(VotingError, match="one ballot"):
        tally_votes([Ballot("a", (1,)), Ballot("a", (2,))], CANDS)


def test_rank_weight_is_one_for_first_choice():
    assert rank_weight(0, 3) == 1.0
    assert rank_weight(2, 3) == pytest.approx(1 / 3)


@given(
    st.lists(st.lists(st.integers(0, 30), min_size=1, max_size=4), min_size=1, max_size=6),
    st.randoms(use_true_random=False),
)
def test_winner_does_not_depend_on_ballot_order(votes, rnd):
    ballots = [Ballot(f"v{k}", tuple(v)) for k, v in enumerate(votes)]
    shuffled = list(ballots)
    rnd.shuffle(shuffled)
    a = tally_votes(ballots, CANDS, top_m=3, depths_m=DEPTHS)
    b = tally_votes(shuffled, CANDS, top_m=3, depths_m=DEPTHS)
    assert a.winner_index == b.winner_index
    assert max(t.votes for t in a.tallies) == a.tallies[0].votes
