import pytest
from PIL import Image

from fingerplan.physics.cases import simulate_part
from fingerplan.physics.render import RenderUnavailable, frame_strip, slip_plot


def test_slip_plot(cube_plan, tmp_path):
    sim = simulate_part(cube_plan, "cube30", ("nominal", "friction"), trace=True)
    path = slip_plot(sim, tmp_path / "slip.png")
    with Image.open(path) as image:
        assert image.size[0] > 400 and image.size[1] > 200
    untraced = simulate_part(cube_plan, "cube30", ("nominal",))
    with pytest.raises(ValueError, match="trace"):
        slip_plot(untraced, tmp_path / "none.png")


@pytest.mark.slow
def test_frame_strip_renders_offscreen(cube_plan, tmp_path):
    try:
        result = frame_strip(cube_plan, "cube30", tmp_path / "frames.png", width=160, height=120)
    except RenderUnavailable as error:  # no headless GL: `make test` installs it
        pytest.skip(str(error))
    assert result["frames"][0] == "above the part" and len(result["frames"]) == 6
    with Image.open(result["path"]) as image:
        assert image.size == (6 * 160, 120 + 18)
        # Something was drawn: the frames are not one flat colour.
        lo, hi = image.convert("L").getextrema()
        assert hi - lo > 50


@pytest.mark.slow
def test_no_gl_backend_is_a_clear_message(cube_plan, tmp_path):
    with pytest.raises(RenderUnavailable) as error:
        frame_strip(cube_plan, "cube30", tmp_path / "frames.png", backends=("nonexistent",))
    assert "nonexistent" in str(error.value)
    assert "MUJOCO_GL" in str(error.value)
