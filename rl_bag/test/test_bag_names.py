"""Default bag names: stamped to the second like ``ros2 bag record``'s, never an existing bag."""
import re

from rl_bag.launch import Recording, default_bag_name


def test_a_default_name_is_stamped_and_skips_the_bags_already_there(tmp_path, monkeypatch):
    monkeypatch.setattr('time.strftime', lambda fmt: fmt.replace('%Y_%m_%d-%H_%M_%S',
                                                                  '2026_12_22-13_16_40'))
    assert default_bag_name('demo', str(tmp_path)) == 'demo_2026_12_22-13_16_40'
    (tmp_path / 'demo_2026_12_22-13_16_40').mkdir()
    assert default_bag_name('demo', str(tmp_path)) == 'demo_2026_12_22-13_16_40_2'
    (tmp_path / 'demo_2026_12_22-13_16_40_2').write_text('')   # any entry counts
    assert default_bag_name('demo', str(tmp_path)) == 'demo_2026_12_22-13_16_40_3'
    assert Recording(str(tmp_path)).bag_dir == str(tmp_path / 'run_2026_12_22-13_16_40')


def test_the_stamp_is_the_local_time_to_the_second(tmp_path):
    assert re.fullmatch(r'run_\d{4}_\d{2}_\d{2}-\d{2}_\d{2}_\d{2}',
                        default_bag_name(bags_dir=str(tmp_path)))
