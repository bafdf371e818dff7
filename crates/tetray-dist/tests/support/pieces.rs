//! Test support shared by the MPI tests of tetray-dist and of the CLI (`#[path]`-included): a mesh's
//! pieces written as ASCII `.vtu` files and a `.pvtu` naming them.

/// Writes `mesh` (its tets and point field `density`) as an ASCII `.vtu` file.
pub fn write_vtu(path: &std::path::Path, mesh: &tetray::Mesh) {
    let join = |v: Vec<String>| v.join(" ");
    let density = &mesh.field("density").expect("density").values;
    let points = join(mesh.points().iter().flatten().map(|x| format!("{x:?}")).collect());
    let connectivity = join(mesh.tets().iter().flatten().map(|v| v.to_string()).collect());
    let offsets = join((1..=mesh.tets().len()).map(|c| (4 * c).to_string()).collect());
    let types = join(vec!["10".to_string(); mesh.tets().len()]);
    let text = format!(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n\
         <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n\
         <PointData><DataArray type=\"Float64\" Name=\"density\" format=\"ascii\">{}</DataArray></PointData>\n\
         <Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{points}</DataArray></Points>\n\
         <Cells><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{connectivity}</DataArray>\n\
         <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{offsets}</DataArray>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{types}</DataArray></Cells>\n\
         </Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
        mesh.points().len(),
        mesh.tets().len(),
        join(density.iter().map(|x| format!("{x:?}")).collect()),
    );
    std::fs::write(path, text).expect("write piece");
}

/// Writes a `.pvtu` of the pieces `sources` (`<Piece Source="..."/>` lines), with a `density` point array.
pub fn write_pvtu(path: &std::path::Path, sources: &str) {
    std::fs::write(
        path,
        format!(
            "<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\">\n<PUnstructuredGrid GhostLevel=\"0\">\n\
             <PPointData><PDataArray type=\"Float64\" Name=\"density\"/></PPointData>\n\
             <PPoints><PDataArray type=\"Float64\" NumberOfComponents=\"3\"/></PPoints>\n{sources}\
             </PUnstructuredGrid>\n</VTKFile>\n"
        ),
    )
    .expect("pvtu");
}
