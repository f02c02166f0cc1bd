<scene>
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
<mesh type="obj">
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</mesh>
</scene>
