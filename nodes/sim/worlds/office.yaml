# The bundled office world (like the paper's demo: from a corridor to the pantry).
# Map frame, metres. 20 m × 12 m: a corridor (y 5..7) with reception, restroom and pantry to the
# south and the meeting room and open office to the north. Doors are 1.2 m wide.
name: office
wall_thickness: 0.1
wall_height: 2.6
rooms:
  - name: corridor
    polygon: [[0, 5], [20, 5], [20, 7], [0, 7]]
    floor_color: [150, 150, 165]
  - name: reception
    polygon: [[0, 0], [9, 0], [9, 5], [0, 5]]
    floor_color: [190, 160, 120]
  - name: restroom
    polygon: [[9, 0], [13, 0], [13, 5], [9, 5]]
    floor_color: [200, 215, 225]
  - name: pantry
    polygon: [[13, 0], [20, 0], [20, 5], [13, 5]]
    floor_color: [215, 200, 170]
  - name: meeting room
    polygon: [[0, 7], [7, 7], [7, 12], [0, 12]]
    floor_color: [120, 130, 170]
  - name: open office
    polygon: [[7, 7], [20, 7], [20, 12], [7, 12]]
    floor_color: [160, 170, 150]
walls:
  - {from: [0, 0], to: [20, 0]}
  - {from: [20, 0], to: [20, 12]}
  - {from: [20, 12], to: [0, 12]}
  - {from: [0, 12], to: [0, 0]}
  # corridor, south side: doors to reception, restroom, pantry
  - from: [0, 5]
    to: [20, 5]
    doors: [{at: 4.5, width: 1.2}, {at: 11.0, width: 1.2}, {at: 16.5, width: 1.2}]
    texture: wall_corridor2
  # corridor, north side: doors to the meeting room and (twice) the open office
  - from: [0, 7]
    to: [20, 7]
    doors: [{at: 3.5, width: 1.2}, {at: 10.0, width: 1.2}, {at: 16.0, width: 1.2}]
    texture: wall_corridor2
  - {from: [9, 0], to: [9, 5], color: [210, 230, 235]}
  - {from: [13, 0], to: [13, 5], color: [235, 225, 200]}
  - {from: [7, 7], to: [7, 12], color: [200, 205, 230]}
furniture:
  - {name: pantry table, center: [16.5, 2.6], size: [1.2, 0.8], height: 0.75, color: [170, 120, 70]}
  - {name: cubicle, center: [9.9, 1.0], size: [1.6, 1.8], height: 2.0, color: [120, 160, 170], texture: wall_corridor}
  - {name: reception desk, center: [5.0, 2.2], size: [2.0, 0.7], height: 1.0, color: [200, 180, 150]}
  - {name: armchair, center: [0.6, 3.5], size: [0.7, 0.7], height: 0.8, color: [90, 60, 120]}
  - {name: meeting table, center: [3.8, 9.6], size: [2.4, 1.1], height: 0.75, color: [120, 80, 50]}
  - {name: desk row, center: [14.0, 10.8], size: [2.8, 0.8], height: 0.75, color: [180, 150, 110]}
  - {name: cabinet, center: [7.45, 11.5], size: [0.6, 0.8], height: 1.2, color: [100, 100, 110], texture: lab_red}
objects:
  # pantry
  - {name: water dispenser, room: pantry, position: [14.0, 0.35], size: [0.4, 0.4], height: 1.2, color: [60, 140, 230], texture: lab_red2}
  - {name: coffee machine, room: pantry, position: [15.2, 0.35], size: [0.45, 0.4], height: 1.0, color: [110, 60, 30], texture: desk}
  - {name: sink, room: pantry, position: [17.6, 0.4], size: [0.7, 0.5], height: 0.9, color: [205, 205, 215], texture: desk2}
  - {name: fridge, room: pantry, position: [19.55, 1.2], size: [0.7, 0.7], height: 1.8, color: [240, 240, 245], texture: wall_corridor}
  - {name: microwave, room: pantry, position: [19.6, 2.8], size: [0.5, 0.6], height: 1.0, color: [45, 45, 50], texture: lab_red}
  # meeting room
  - {name: whiteboard, room: meeting room, position: [3.5, 11.88], size: [1.8, 0.1], height: 2.0, color: [250, 250, 250], texture: wall_corridor2}
  - {name: projector screen, room: meeting room, position: [0.12, 9.5], size: [0.1, 1.8], height: 2.2, color: [255, 250, 225], texture: desk}
  # open office
  - {name: desk, room: open office, position: [10.5, 11.0], size: [1.4, 0.7], height: 0.75, color: [160, 120, 70], texture: desk}
  - {name: printer, room: open office, position: [19.6, 8.0], size: [0.6, 0.5], height: 1.0, color: [70, 75, 90], texture: desk2}
  # reception
  - {name: sofa, room: reception, position: [2.2, 0.5], size: [2.0, 0.8], height: 0.8, color: [150, 40, 40], texture: lab_red2}
  - {name: plant, room: reception, position: [8.5, 4.4], size: [0.45, 0.45], height: 1.3, color: [40, 150, 50], texture: desk2}
  # restroom
  - {name: sink, room: restroom, position: [12.7, 2.5], size: [0.5, 0.6], height: 0.9, color: [225, 230, 240], texture: desk2}
  - {name: hand dryer, room: restroom, position: [12.8, 1.2], size: [0.25, 0.3], height: 1.4, color: [180, 185, 190], texture: lab_red}
randomize: {object_jitter: 0.3, furniture_jitter: 0.25, furniture_yaw_jitter: 0.2, lighting: [0.7, 1.3]}
