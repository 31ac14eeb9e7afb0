# Line following: the study's 3-sensor rule and the EPFL modular controller, with and without boxes.
name: line
algorithms: [line_simple, line_modular]
worlds: [line_track, line_track_boxes, epuck_line]
seeds: 5
duration: 300
task: line
quick: {worlds: 1, seeds: 1, duration: 60}
