"""docs/howto.md's worked examples run as they are written: a controller, a scenario, a metric
and a claim (each block's own asserts check what it claims)."""
import re
from pathlib import Path

import pytest

HOWTO = Path(__file__).resolve().parents[1] / 'docs' / 'howto.md'
BLOCKS = re.findall(r'```python\n(.*?)```', HOWTO.read_text(), flags=re.S)


def test_the_page_has_its_four_examples():
    assert len(BLOCKS) == 4
    titles = re.findall(r'^## (.+)$', HOWTO.read_text(), flags=re.M)
    assert titles == ['A controller', 'A scenario', 'A metric', 'A claim']


@pytest.mark.parametrize('i', range(len(BLOCKS)), ids=['controller', 'scenario', 'metric', 'claim'])
def test_example_runs(i, tmp_path):
    exec(compile(BLOCKS[i], f'docs/howto.md block {i + 1}', 'exec'), {'tmp': tmp_path, '__name__': 'howto'})


def test_an_example_that_breaks_fails():
    """The blocks' asserts are real: the controller block with a gain missing is refused by name."""
    broken = BLOCKS[0].replace("'d_att': 20.0}", '}')
    with pytest.raises(ValueError, match=r"missing pd gain\(s\) \['d_att'\]"):
        exec(compile(broken, 'broken', 'exec'), {'tmp': None, '__name__': 'howto'})
