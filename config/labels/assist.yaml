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
  - {id: 12, name: sign, color: [220, 220, 0], role: obstacle}
  - {id: 13, name: fence, color: [190, 153, 90], role: obstacle}
  - {id: 14, name: rider, color: [255, 0, 0], role: obstacle}
# How other label sets map onto this one (their class name -> ours; unlisted -> ignore).
mappings:
  camvid:
    Sky: sky
    Building: building
    Pole: pole
    Road: road
    Pavement: sidewalk
    Tree: vegetation
    SignSymbol: sign
    Fence: fence
    Car: vehicle
    Pedestrian: person
    Bicyclist: rider
  cityscapes:
    road: road
    sidewalk: sidewalk
    parking: road
    building: building
    wall: building
    fence: fence
    guard rail: fence
    pole: pole
    polegroup: pole
    traffic light: sign
    traffic sign: sign
    vegetation: vegetation
    terrain: terrain
    sky: sky
    person: person
    rider: rider
    car: vehicle
    truck: vehicle
    bus: vehicle
    caravan: vehicle
    trailer: vehicle
    train: vehicle
    motorcycle: vehicle
    bicycle: vehicle
    bridge: building
    tunnel: building
    static: obstacle
  # Mapillary Vistas v1.2 names (config.json); the ERF-PSPNet paper's traversability selection.
  vistas:
    construction--flat--road: road
    construction--flat--service-lane: road
    construction--flat--parking: road
    construction--flat--bike-lane: road
    construction--flat--sidewalk: sidewalk
    construction--flat--pedestrian-area: sidewalk
    construction--flat--curb-cut: sidewalk
    construction--barrier--curb: curb
    construction--flat--crosswalk-plain: crosswalk
    marking--crosswalk-zebra: crosswalk
    marking--general: road
    nature--terrain: terrain
    nature--sand: terrain
    nature--snow: terrain
    construction--structure--building: building
    construction--barrier--wall: building
    construction--structure--bridge: building
    construction--structure--tunnel: building
    construction--barrier--fence: fence
    construction--barrier--guard-rail: fence
    construction--barrier--other-barrier: obstacle
    nature--vegetation: vegetation
    object--support--pole: pole
    object--support--utility-pole: pole
    object--street-light: pole
    object--support--traffic-sign-frame: pole
    object--traffic-light: sign
    object--traffic-sign--front: sign
    object--traffic-sign--back: sign
    object--billboard: sign
    object--banner: sign
    object--vehicle--car: vehicle
    object--vehicle--bus: vehicle
    object--vehicle--truck: vehicle
    object--vehicle--motorcycle: vehicle
    object--vehicle--bicycle: vehicle
    object--vehicle--caravan: vehicle
    object--vehicle--trailer: vehicle
    object--vehicle--other-vehicle: vehicle
    object--vehicle--on-rails: vehicle
    object--vehicle--wheeled-slow: vehicle
    human--person: person
    human--rider--bicyclist: rider
    human--rider--motorcyclist: rider
    human--rider--other-rider: rider
    nature--sky: sky
    object--bench: obstacle
    object--bike-rack: obstacle
    object--fire-hydrant: obstacle
    object--junction-box: obstacle
    object--mailbox: obstacle
    object--phone-booth: obstacle
    object--trash-can: obstacle
    object--catch-basin: road
    object--manhole: road
    object--pothole: road
