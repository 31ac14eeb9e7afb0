# Every experiment of the study, each into results/study/<name>/.
name: study
include: [vacuum.yaml, bug2.yaml, odometry.yaml, line.yaml, wall.yaml, avoid.yaml, grid10.yaml]
