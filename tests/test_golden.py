"""Every fixtures/<stage>/ folder: run the stage on its inputs, compare with golden.mcap."""

import pytest

from cbtest import golden_folders


@pytest.mark.parametrize("folder", golden_folders(), ids=lambda p: p.name)
def test_golden(folder, golden):
    golden(folder)
