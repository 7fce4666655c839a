# Cityscapes gtFine labelIds (*_gtFine_labelIds.png), ids 0-33 as in cityscapesScripts.
name: cityscapes
description: Cityscapes labelIds (34 classes); map with the assist set's `cityscapes` mapping.
ignore_index: 255
classes:
  - {id: 0, name: "unlabeled", color: [0, 0, 0], role: ignore}
  - {id: 1, name: "ego vehicle", color: [0, 0, 0], role: ignore}
  - {id: 2, name: "rectification border", color: [0, 0, 0], role: ignore}
  - {id: 3, name: "out of roi", color: [0, 0, 0], role: ignore}
  - {id: 4, name: "static", color: [0, 0, 0], role: obstacle}
  - {id: 5, name: "dynamic", color: [111, 74, 0], role: ignore}
  - {id: 6, name: "ground", color: [81, 0, 81], role: other}
  - {id: 7, name: "road", color: [128, 64, 128], role: traversable}
  - {id: 8, name: "sidewalk", color: [244, 35, 232], role: traversable}
  - {id: 9, name: "parking", color: [250, 170, 160], role: traversable}
  - {id: 10, name: "rail track", color: [230, 150, 140], role: other}
  - {id: 11, name: "building", color: [70, 70, 70], role: obstacle}
  - {id: 12, name: "wall", color: [102, 102, 156], role: obstacle}
  - {id: 13, name: "fence", color: [190, 153, 153], role: obstacle}
  - {id: 14, name: "guard rail", color: [180, 165, 180], role: obstacle}
  - {id: 15, name: "bridge", color: [150, 100, 100], role: obstacle}
  - {id: 16, name: "tunnel", color: [150, 120, 90], role: obstacle}
  - {id: 17, name: "pole", color: [153, 153, 153], role: obstacle}
  - {id: 18, name: "polegroup", color: [153, 153, 153], role: obstacle}
  - {id: 19, name: "traffic light", color: [250, 170, 30], role: obstacle}
  - {id: 20, name: "traffic sign", color: [220, 220, 0], role: obstacle}
  - {id: 21, name: "vegetation", color: [107, 142, 35], role: obstacle}
  - {id: 22, name: "terrain", color: [152, 251, 152], role: other}
  - {id: 23, name: "sky", color: [70, 130, 180], role: other}
  - {id: 24, name: "person", color: [220, 20, 60], role: obstacle}
  - {id: 25, name: "rider", color: [255, 0, 0], role: obstacle}
  - {id: 26, name: "car", color: [0, 0, 142], role: obstacle}
  - {id: 27, name: "truck", color: [0, 0, 70], role: obstacle}
  - {id: 28, name: "bus", color: [0, 60, 100], role: obstacle}
  - {id: 29, name: "caravan", color: [0, 0, 90], role: obstacle}
  - {id: 30, name: "trailer", color: [0, 0, 110], role: obstacle}
  - {id: 31, name: "train", color: [0, 80, 100], role: obstacle}
  - {id: 32, name: "motorcycle", color: [0, 0, 230], role: obstacle}
  - {id: 33, name: "bicycle", color: [119, 11, 32], role: obstacle}
