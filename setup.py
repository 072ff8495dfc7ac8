"""gr_drl_ros: live goal recognition for navigating robots with a TD3 critic (GR_DRL)."""

from glob import glob

from setuptools import setup

PACKAGE = "gr_drl_ros"
SUBPACKAGES = ("core", "nodes", "bags", "evaluation", "training", "benchmarks")

EXECUTABLES = {
    "sim_node": "gr_drl_ros.nodes.sim_node:main",
    "navigator_node": "gr_drl_ros.nodes.navigator_node:main",
    "recognizer_node": "gr_drl_ros.nodes.recognizer_node:main",
    "record_bag": "gr_drl_ros.bags.record:main",
    "replay_bag": "gr_drl_ros.bags.replay:main",
    "evaluate": "gr_drl_ros.evaluation.cli:main",
    "train_td3": "gr_drl_ros.training.train:main",
    "validate_td3": "gr_drl_ros.training.validate_td3:main",
    "benchmark": "gr_drl_ros.benchmarks.cli:main",
    "demo": "gr_drl_ros.demo:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE, "sim_bridge"] + [f"{PACKAGE}.{sub}" for sub in SUBPACKAGES],
    package_data={"sim_bridge": ["worlds/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/models", glob("models/*.pt") + glob("models/*.md") + glob("models/*.png")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/worlds", glob("sim_bridge/worlds/*.yaml")),
        (f"share/{PACKAGE}/rviz", glob("rviz/*.rviz")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="gr_drl_ros developers",
    maintainer_email="gr-drl-ros@example.org",
    description="Online goal recognition in continuous navigation with a TD3 critic (GR_DRL) for ROS 2 Jazzy",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)
