"""The long-horizon queries: tolerant parsing of plan and verification answers, and the checks that need the query."""

import numpy as np
import pytest

from zerodex.vlm.long_horizon import Subtask, TaskPlanQuery, TaskVerifyQuery
from zerodex.vlm.parsing import parse_answer
from zerodex.vlm.prompts import render_prompt
from zerodex.vlm.queries import QueryImage

IMG = (QueryImage("left", np.zeros((8, 8, 3), np.uint8)), QueryImage("right", np.zeros((8, 8, 3), np.uint8)))
A = Subtask(instruction="put the apple in the red basket", object="apple", destination="red_basket")
B = Subtask(instruction="put the box in the blue basket", object="box", destination="blue_basket")


def verify(**kw):
    return TaskVerifyQuery(instruction="sort", images=IMG, original_plan=(A, B), current_task=A, queue=(B,), **kw)


GOOD = '{"scene": "s", "holding": null, "last_outcome": "succeeded", "tasks": [{"instruction": "put the box in the blue basket"}], "decision": "continue"}'


@pytest.mark.parametrize("text", [
    GOOD,
    "```json\n" + GOOD + "\n```",
    "Here is my judgement: " + GOOD + " Hope this helps.",
    GOOD.replace('"continue"}', '"continue",}'),                    # trailing comma
    GOOD.replace('"continue"', '"Continue"').replace('"succeeded"', '"Success"'),
    GOOD.replace('[{"instruction": "put the box in the blue basket"}]', '["put the box in the blue basket"]'),
    GOOD.replace("null", '"nothing"'),
    "{'scene': 's', 'holding': None, 'last_outcome': 'succeeded', 'tasks': ['put the box in the blue basket'], 'decision': 'continue'}",
])
def test_malformed_verification_answers_parse(text):
    out = parse_answer(verify(), text)
    assert out.ok, out.problems
    assert out.answer.decision == "continue" and out.answer.last_outcome == "succeeded" and out.answer.holding is None
    assert out.answer.tasks[0].instruction == B.instruction


@pytest.mark.parametrize("text,problem", [
    ("no json here", "no JSON"),
    ('{"scene": "s", "holding": null, "last_outcome": "failed", "tasks": [], "decision": "retry"}', "needs the queue"),
    ('{"scene": "s", "holding": null, "last_outcome": "succeeded", "tasks": ["x"], "decision": "retry"}', "last_outcome is 'succeeded'"),
    ('{"scene": "s", "holding": null, "last_outcome": "succeeded", "tasks": ["x"], "decision": "done"}', "decision 'done'"),
    ('{"scene": "s", "holding": null, "last_outcome": "maybe", "tasks": ["x"], "decision": "continue"}', "last_outcome"),
    ('{"scene": "s", "holding": null, "last_outcome": "failed", "tasks": ["x"], "decision": "give up"}', "decision"),
])
def test_unusable_verification_answers_say_why(text, problem):
    out = parse_answer(verify(), text)
    assert not out.ok and any(problem in p for p in out.problems), out.problems


def test_retry_is_refused_once_the_budget_is_spent():
    text = '{"scene": "s", "holding": null, "last_outcome": "failed", "tasks": ["x"], "decision": "retry"}'
    assert parse_answer(verify(retries_used=3, retry_budget=4), text).ok
    out = parse_answer(verify(retries_used=4, retry_budget=4), text)
    assert not out.ok and "budget" in out.problems[0]


def test_plan_answers_need_distinct_subtasks():
    q = TaskPlanQuery(instruction="sort", images=IMG)
    assert parse_answer(q, '{"scene": "s", "tasks": ["a", "b"]}').ok
    assert not parse_answer(q, '{"scene": "s", "tasks": ["a", "A"]}').ok
    assert not parse_answer(q, '{"scene": "s", "tasks": []}').ok


def test_the_verification_prompt_carries_goal_plan_history_and_beliefs():
    text = render_prompt(verify(robot_report="hand closed on nothing", retries_used=2)).text
    assert "sort" in text and "1. put the apple in the red basket [apple -> red_basket]" in text
    assert "hand closed on nothing" in text and "Retries used: 2 of 4" in text and '"decision"' in text
    assert render_prompt(verify()).template_tag == "task_verify@1"
