# The product's unified label set: what the segmenter predicts and synthetic walks are labelled with.
name: assist
description: >-
  Traversability-oriented street classes for pedestrians (after the ERF-PSPNet paper's Vistas
  selection). Crosswalk covers the whole painted crossing; curb covers the curb face and curb stone.
ignore_index: 255
classes:
  - {id: 0, name: road, color: [128, 64, 128], role: traversable}
  - {id: 1, name: sidewalk, color: [244, 35, 232], role: traversable}
  - {id: 2, name: curb, color: [255, 170, 0], role: curb}
  - {id: 3, name: crosswalk, color: [200, 200, 255], role: traversable}
  - {id: 4, name: terrain, color: [152, 251, 152], role: other}
  - {id: 5, name: building, color: [70, 70, 70], role: obstacle}
  - {id: 6, name: vegetation, color: [107, 142, 35], role: obstacle}
  - {id: 7, name: pole, color: [153, 153, 153], role: obstacle}
  - {id: 8, name: vehicle, color: [0, 0, 142], role: obstacle}
  - {id: 9, name: person, color: [220, 20, 60], role: obstacle}
  - {id: 10, name: sky, color: [70, 130, 180], role: other}
  - {id: 11, name: obstacle, color: [190, 153, 153], role: obstacle}
