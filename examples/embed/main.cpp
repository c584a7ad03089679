// Sculpts a small piece, checks its mass against its mesh and writes both: the least a C++
// program needs to use the engine. Exits non-zero if the figures disagree.
#include <vdbclay/core/Clay.h>

#include <iostream>

int main(int argc, char** argv)
{
    const std::string out = argc > 1 ? argv[1] : ".";
    try {
        vdbclay::Clay clay(0.5);
        clay.addSphere({0.0, 0.0, 0.0}, 8.0);
        clay.addCapsule({0.0, 0.0, 6.0}, {0.0, 0.0, 14.0}, 3.0);
        clay.removeSphere({0.0, -8.0, 0.0}, 3.0);
        const vdbclay::TriangleMesh mesh = clay.mesh();
        const double mass = clay.mass(), volume = vdbclay::enclosedVolume(mesh);
        std::cout << "mass " << mass << ", mesh volume " << volume << ", " << mesh.triangles.size()
                  << " triangles\n";
        vdbclay::saveMesh(mesh, out + "/embed.glb");
        clay.save(out + "/embed.vdb");
        // The iso surface lies a fraction of a voxel inside the soft edge that holds the mass.
        const bool agree = volume < mass && volume > 0.9 * mass;
        if (!agree) std::cerr << "the mesh volume and the mass disagree\n";
        return agree ? 0 : 1;
    } catch (const vdbclay::Error& e) {
        std::cerr << "vdbclay: " << e.what() << "\n";
        return 2;
    }
}
