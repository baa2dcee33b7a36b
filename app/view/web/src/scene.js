// Draws foxglove.SceneUpdate entities in three.js: line strips as tubes of their thickness (WebGL
// lines are one pixel wide whatever their width), arrows, spheres. Unlit colours (MeshBasicMaterial),
// so a pixel of the needle has the needle's colour exactly where the screenshot test looks.
// Each entity hangs in its frame_id (a frame of /tf whose parent is the world), re-posed every
// render because the stitch frame moves with the stitch adaptation.
import * as THREE from "three";

function poseMatrix(pose) {
  const p = pose.position, q = pose.orientation;
  return new THREE.Matrix4().compose(new THREE.Vector3(p.x, p.y, p.z), new THREE.Quaternion(q.x, q.y, q.z, q.w),
    new THREE.Vector3(1, 1, 1));
}

function material(c) {
  // Foxglove colours are sRGB: the pixel of a colour (1, 0.8, 0) is (255, 204, 0).
  const color = new THREE.Color().setRGB(c.r, c.g, c.b, THREE.SRGBColorSpace);
  return new THREE.MeshBasicMaterial({ color, transparent: c.a < 1, opacity: c.a });
}

function lineMesh(line) {
  const pts = line.points.map((p) => new THREE.Vector3(p.x, p.y, p.z));
  if (pts.length < 2) return null;
  const path = new THREE.CurvePath();
  for (let i = 1; i < pts.length; i++) path.add(new THREE.LineCurve3(pts[i - 1], pts[i]));
  const geometry = new THREE.TubeGeometry(path, pts.length - 1, Math.max(line.thickness / 2, 1e-5), 8, false);
  const mesh = new THREE.Mesh(geometry, material(line.color));
  mesh.applyMatrix4(poseMatrix(line.pose));
  return mesh;
}

function arrowMesh(a) {
  const group = new THREE.Group();
  const shaft = new THREE.Mesh(new THREE.CylinderGeometry(a.shaft_diameter / 2, a.shaft_diameter / 2, a.shaft_length, 12),
    material(a.color));
  shaft.rotation.z = -Math.PI / 2;  // three's cylinder runs along y, a Foxglove arrow along x
  shaft.position.x = a.shaft_length / 2;
  const head = new THREE.Mesh(new THREE.ConeGeometry(a.head_diameter / 2, a.head_length, 12), material(a.color));
  head.rotation.z = -Math.PI / 2;
  head.position.x = a.shaft_length + a.head_length / 2;
  group.add(shaft, head);
  group.applyMatrix4(poseMatrix(a.pose));
  return group;
}

function sphereMesh(s) {
  const mesh = new THREE.Mesh(new THREE.SphereGeometry(0.5, 16, 12), material(s.color));
  mesh.scale.set(s.size.x, s.size.y, s.size.z);
  mesh.applyMatrix4(poseMatrix(s.pose));
  return mesh;
}

function dispose(object) {
  object.traverse((o) => {
    if (o.geometry) o.geometry.dispose();
    if (o.material) o.material.dispose();
  });
}

export class SceneEntities {
  constructor(scene, frames) {
    this.scene = scene;
    this.frames = frames;
    this.byId = new Map();  // id -> {group, entity, localPoints}
  }

  remove(id) {
    const e = this.byId.get(id);
    if (!e) return;
    this.scene.remove(e.group);
    dispose(e.group);
    this.byId.delete(id);
  }

  apply(update) {
    for (const d of update.deletions) {
      if (d.type === 0) this.remove(d.id);
      else for (const id of [...this.byId.keys()]) this.remove(id);
    }
    for (const entity of update.entities) {
      // The same entity again (only its stamp differs): keep the meshes, building tubes is costly.
      const key = JSON.stringify({ ...entity, timestamp: null });
      const old = this.byId.get(entity.id);
      if (old && old.key === key) continue;
      this.remove(entity.id);
      const group = new THREE.Group();
      group.matrixAutoUpdate = false;
      for (const l of entity.lines) { const m = lineMesh(l); if (m) group.add(m); }
      for (const a of entity.arrows) group.add(arrowMesh(a));
      for (const s of entity.spheres) group.add(sphereMesh(s));
      const localPoints = entity.lines.flatMap((l) => {
        const m = poseMatrix(l.pose);
        return l.points.map((p) => new THREE.Vector3(p.x, p.y, p.z).applyMatrix4(m));
      });
      this.scene.add(group);
      this.byId.set(entity.id, { group, entity, localPoints, key });
    }
    this.updateFrames();
  }

  updateFrames() {
    for (const e of this.byId.values()) {
      const frame = this.frames.get(e.entity.frame_id);
      e.group.visible = !!frame;
      if (frame) e.group.matrix.copy(frame);
      e.group.matrixWorldNeedsUpdate = true;
    }
  }

  // The entity's line points in the world, as [x, y, z], or null.
  worldPoints(id) {
    const e = this.byId.get(id);
    const frame = e && this.frames.get(e.entity.frame_id);
    if (!e || !frame) return null;
    return e.localPoints.map((p) => p.clone().applyMatrix4(frame).toArray());
  }

  metadata(id) {
    const e = this.byId.get(id);
    if (!e) return null;
    return Object.fromEntries(e.entity.metadata.map((kv) => [kv.key, kv.value]));
  }
}
