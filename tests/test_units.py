"""modalctl.analysis.units: the SI units of gains and H2 norms from ag."""



from modalctl.analysis import units


def test_h2_units_follow_from_the_signal_and_ag():
    # |G| in output unit per m/s^2; ||G||_2 in that times s^-1/2
    assert [units.gain_unit(s) for s in ("z[0]", "drift[2]", "v[1]", "a[5]", "u[0]")] \
        == ["s^2", "s^2", "s", "1", "N s^2/m"]
    assert [units.h2_unit(s) for s in ("z[0]", "drift[2]", "v[1]", "a[5]", "u[0]", "u")] \
        == ["s^1.5", "s^1.5", "s^0.5", "s^-0.5", "N s^1.5/m", "N s^1.5/m"]
