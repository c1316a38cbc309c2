"""experiments.soak's verdict on made-up samples: a warm-up that levels off passes, a leak or a new thread fails."""

from experiments.soak import MEASURES, report_growth


def samples(rss: list[float], threads: list[int] | None = None) -> list[dict[str, dict[str, float]]]:
    threads = threads or [10] * len(rss)
    rows = []
    for r, t in zip(rss, threads, strict=True):
        row = {m: 0.0 for m in MEASURES}
        row.update(rss=r, threads=t)
        rows.append({"world": row})
    return rows


def test_a_warm_up_that_levels_off_is_no_growth(capsys):
    # +6 MiB over the first 80 episodes, flat afterwards: what world's allocator does over 200 episodes.
    rss = [146 + min(i, 80) * 0.075 for i in range(200)]
    assert report_growth(samples(rss), rss_slack=5.0, restarts=0) == 0
    out = capsys.readouterr().out
    assert "no growth" in out and "+0.0 from the middle" in out


def test_a_leak_that_grows_to_the_end_fails(capsys):
    rss = [146 + i * 0.06 for i in range(200)]  # 12 MiB over the soak, 6 over its second half
    assert report_growth(samples(rss), rss_slack=5.0, restarts=0) == 1
    assert "growth in: world" in capsys.readouterr().out


def test_one_more_thread_fails_whatever_the_memory():
    threads = [10] * 150 + [11] * 50
    assert report_growth(samples([100.0] * 200, threads), rss_slack=5.0, restarts=0) == 1


def test_a_restart_fails():
    assert report_growth(samples([100.0] * 20), rss_slack=5.0, restarts=1) == 1
