import numpy as np


def test_behaviour_kinds_of_scripted_networks():
    """A network whose wheels are always on drives into a wall and stays there (stuck); one
    whose wheels are always off never drives."""
    from pipeline.evaluation.boolnet_behaviour import behaviour
    from pipeline.models.boolnet import random_networks
    from pipeline.sim.proximity_coupling import ProximityEnvironment

    net = random_networks(np.random.default_rng(0), 2, 10, 0.5)
    rows = np.arange(2)[:, None]
    net.tables[rows, net.output_nodes] = np.array([1, 0], np.uint8)[:, None, None]
    env = ProximityEnvironment("arena_thesis", 2, np.random.default_rng(1), noise=0.0)
    out = behaviour(env, net, 600)
    assert out["kind"].tolist() == ["stuck", "not_driving"]
    assert out["both_on"][0] == 1.0 and out["stopped"][1] == 1.0 and out["fitness"][1] == 0.0
